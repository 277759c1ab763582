// The particle filter's edges, each with a known answer: a GPS fix on a Gaussian prior
// (closed-form posterior), recovery particles when the likelihood collapses, off-map
// particles, the ESS trigger, KLD's count, bad input and determinism.
#include <gtest/gtest.h>

#include <opencv2/core/utility.hpp>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "satloc/pf/localizer.h"
#include "satloc/pf/synthetic.h"

using namespace satloc::pf;

namespace {

std::shared_ptr<const PfMap> mapOf(const SyntheticWorld& w) {
  return std::make_shared<const PfMap>(buildPfMap(w.grid, w.road, w.features, satloc::maps::LayerParams{}));
}

PfParams quietParams() {
  PfParams p;
  p.motion.sigma_theta_rad = p.motion.sigma_v_mps = 0.0;
  return p;
}

template <typename F>
std::string errorOf(F f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(PfGps, FixOnAGaussianPriorGivesTheKalmanPosterior) {
  PfParams p = quietParams();
  p.resample.ess_fraction = 0.0;
  ParticleFilter pf(p);
  const double s0 = 3.0, s = 2.0;
  pf.initKnown(0.0, {0, 0, 0}, Eigen::Vector3d(s0 * s0, s0 * s0, 1e-6).asDiagonal(), 0.0, 200000);
  pf.predict(0.1, OdometryStep{0.1, 0.0, 0.0});
  pf.weightGps(Eigen::Vector2d(3.0, -1.0), s);
  pf.finishFrame();
  const double gain = s0 * s0 / (s0 * s0 + s * s), var = s0 * s0 * s * s / (s0 * s0 + s * s);
  const auto w = pf.weights();
  double mx = 0, my = 0, vx = 0;
  for (std::size_t i = 0; i < w.size(); ++i) mx += w[i] * pf.particles().x[i], my += w[i] * pf.particles().y[i];
  for (std::size_t i = 0; i < w.size(); ++i) vx += w[i] * std::pow(pf.particles().x[i] - mx, 2);
  const double se = std::sqrt(var / pf.stats().ess);
  EXPECT_NEAR(mx, 3.0 * gain, 4 * se);
  EXPECT_NEAR(my, -1.0 * gain, 4 * se);
  EXPECT_NEAR(vx, var, 0.03 * var);
}

TEST(PfRecovery, ParticlesAreInjectedOnTheRoadOnlyWhenTheLikelihoodCollapses) {
  const SyntheticWorld world = makeSyntheticWorld(SyntheticWorldParams{});
  const auto map = mapOf(world);
  const std::vector<Pose2> truth = syntheticPoses(lDrive(world));
  LocalizerParams lp;
  lp.pf.resample.alpha_slow = 0.001;
  lp.pf.resample.alpha_fast = 0.1;
  Localizer loc(lp);
  loc.setMap(map);
  loc.initKnown(0.0, truth[0], Eigen::Vector3d(0.25, 0.25, 0.001).asDiagonal(), 10.0, 2000);
  std::mt19937_64 rng(2);
  int before = 0, after = 0, recovery_frames = 0, frames_with_fresh_off_road = 0;
  for (std::size_t k = 1; k < 60; ++k) {
    FrameInput in;
    in.stamp = 0.1 * k;
    in.step = syntheticStep(truth[k - 1], truth[k], 0.1, 0.0, 0.0, 0.0, rng);
    // From frame 30 on the top views come from another place 40 m to the side: the car was
    // "kidnapped", and no particle explains what it sees.
    const Pose2 seen = k < 30 ? truth[k] : Pose2{truth[k].x, truth[k].y + 40.0, truth[k].theta + 1.0};
    in.top_view = syntheticTopView(world, seen, TopViewParams{}, rng);
    loc.update(in);
    const FrameStats& st = loc.filter().stats();
    (k < 30 ? before : after) += st.recovery_particles;
    if (st.recovery_particles > 0) {
      // This frame's recovery particles were just drawn on road cells; the tracked cloud is
      // near the truth. So at least that many particles far from the truth lie on the road.
      const auto& P = loc.filter().particles();
      int far_on_road = 0;
      for (std::size_t i = 0; i < P.size(); ++i) {
        if (std::hypot(P.x[i] - truth[k].x, P.y[i] - truth[k].y) < 25.0) continue;
        const Eigen::Vector2d uv = map->grid.mapToPixel(Eigen::Vector2d(P.x[i], P.y[i]));
        const int c = static_cast<int>(std::lround(uv.x())), r = static_cast<int>(std::lround(uv.y()));
        far_on_road += c >= 0 && r >= 0 && c < map->road.cols && r < map->road.rows && map->road.at<uint8_t>(r, c);
      }
      // A few recovery particles may be drawn near the truth itself.
      ++recovery_frames;
      frames_with_fresh_off_road += far_on_road < 0.8 * st.recovery_particles;
    }
  }
  EXPECT_EQ(before, 0);
  EXPECT_GT(after, 100);
  EXPECT_GT(recovery_frames, 0);
  EXPECT_EQ(frames_with_fresh_off_road, 0);
}

TEST(PfMapEdges, ParticlesOffTheMapAreCountedAndKeepFiniteWeights) {
  const SyntheticWorld world = makeSyntheticWorld(SyntheticWorldParams{});
  ParticleFilter pf(PfParams{});
  pf.setMap(mapOf(world));
  pf.initKnown(0.0, {5000.0, 0.0, 0.0}, Eigen::Matrix3d::Identity(), 10.0, 1000);
  pf.predict(0.1, OdometryStep{0.1, 1.0, 0.0});
  pf.weightChamfer({Eigen::Vector2f(5, 0), Eigen::Vector2f(10, 2)});
  pf.finishFrame();
  EXPECT_EQ(pf.stats().off_map, 1000u);
  // All take the same outside values: the weights stay equal, the set is not resampled.
  EXPECT_NEAR(pf.stats().ess, 1000.0, 1e-6);
  EXPECT_FALSE(pf.stats().resampled);
  EXPECT_NEAR(pf.chamferCost(pf.particles().pose(0), {Eigen::Vector2f(1, 1)}), 1.0, 1e-9);
}

TEST(PfResampling, EssTriggerAndKldCount) {
  PfParams p = quietParams();
  p.resample.kld = true;
  p.resample.min_particles = 300;
  ParticleFilter pf(p);
  pf.initKnown(0.0, {0.1, 0.1, 0.0}, Eigen::Vector3d(1e-6, 1e-6, 1e-8).asDiagonal(), 5.0, 5000);
  EXPECT_EQ(pf.particles().size(), 5000u);
  pf.predict(0.1, OdometryStep{0.1, 0.0, 0.0});
  pf.finishFrame();  // equal weights: ESS = N, no resampling
  EXPECT_FALSE(pf.stats().resampled);
  pf.predict(0.2, OdometryStep{0.1, 0.0, 0.0});
  pf.weightGps(Eigen::Vector2d(0.1, 0.1), 1e-4);  // splits the tiny cloud's weights sharply
  pf.finishFrame();
  EXPECT_TRUE(pf.stats().resampled);
  // Every particle lies in one KLD bin: the count drops to the minimum.
  EXPECT_EQ(pf.particles().size(), 300u);
  // A wide cloud over 40 m x 40 m and all headings needs many more.
  ParticleFilter wide(p);
  wide.initKnown(0.0, {0, 0, 0}, Eigen::Vector3d(100.0, 100.0, 10.0).asDiagonal(), 5.0, 20000);
  wide.predict(0.1, OdometryStep{0.1, 0.0, 0.0});
  wide.weightGps(Eigen::Vector2d(0.0, 0.0), 5.0);  // ESS / N = 0.36: resampled
  wide.finishFrame();
  ASSERT_TRUE(wide.stats().resampled);
  EXPECT_GT(wide.particles().size(), 10000u);
}

TEST(PfInput, BadInputGetsAClearError) {
  PfParams bad;
  bad.weight.s_I = 0.0;
  EXPECT_NE(errorOf([&] { ParticleFilter pf(bad); }).find("s_I"), std::string::npos);
  bad = PfParams{};
  bad.resample.min_particles = 10, bad.resample.max_particles = 5;
  EXPECT_NE(errorOf([&] { ParticleFilter pf(bad); }).find("min_particles"), std::string::npos);
  ParticleFilter pf(PfParams{});
  EXPECT_THROW(pf.predict(0.1, OdometryStep{}), std::logic_error);
  EXPECT_NE(errorOf([&] { pf.initGlobal(0.0, 0.0, 100); }).find("road map"), std::string::npos);
  EXPECT_THROW(pf.initKnown(0.0, {}, -Eigen::Matrix3d::Identity(), 0.0, 10), std::invalid_argument);
  EXPECT_THROW(pf.initKnown(0.0, {}, Eigen::Matrix3d::Identity(), 0.0, 0), std::invalid_argument);
  pf.initKnown(0.0, {}, Eigen::Matrix3d::Identity(), 0.0, 10);
  EXPECT_NE(errorOf([&] { pf.predict(0.1, OdometryStep{0.0, 1.0, 0.0}); }).find("dt > 0"), std::string::npos);
  EXPECT_THROW(pf.predict(0.1, OdometryStep{0.1, NAN, 0.0}), std::invalid_argument);
  EXPECT_THROW(pf.weightGps(Eigen::Vector2d(0, 0), 0.0), std::invalid_argument);
  auto map = std::make_shared<PfMap>();
  map->grid.width = 10, map->grid.height = 10, map->grid.resolution = 0.5;
  map->road_likelihood = cv::Mat::ones(9, 10, CV_32FC1);
  EXPECT_NE(errorOf([&] { pf.setMap(map); }).find("road_likelihood"), std::string::npos);
  EXPECT_THROW(fromOccupancy(std::vector<int8_t>(99), 10, 10, 1.0f, 0.0f), std::invalid_argument);
  // No top-view features: the chamfer factor is skipped, nothing breaks.
  pf.predict(0.1, OdometryStep{});
  pf.weightChamfer({});
  pf.finishFrame();
  EXPECT_NEAR(pf.stats().ess, 10.0, 1e-9);
}

TEST(PfDeterminism, SameSeedSameParticlesWhateverTheThreadCount) {
  const SyntheticWorld world = makeSyntheticWorld(SyntheticWorldParams{});
  const auto map = mapOf(world);
  const std::vector<Pose2> truth = syntheticPoses(lDrive(world));
  const auto run = [&](int threads) {
    cv::setNumThreads(threads);
    ParticleFilter pf(PfParams{});
    pf.setMap(map);
    pf.initGlobal(0.0, 10.0, 3000);
    std::mt19937_64 rng(4);
    for (std::size_t k = 1; k < 15; ++k) {
      pf.predict(0.1 * k, syntheticStep(truth[k - 1], truth[k], 0.1, 0.02, 0.003, 0.0, rng));
      pf.weightChamfer(syntheticTopView(world, truth[k], TopViewParams{}, rng));
      pf.finishFrame();
    }
    return pf.particles();
  };
  const Particles a = run(1), b = run(2), c = run(2);
  cv::setNumThreads(-1);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.theta, b.theta);
  EXPECT_EQ(b.y, c.y);
  EXPECT_EQ(b.log_weight, c.log_weight);
}

// A VO step that VO did not see (it restarted across a gap, or jumped back to its origin):
// the particles move by their own speeds and headings, and the step's garbage motion neither
// moves nor weighs them.
TEST(PfUnobservedStep, ParticlesMoveByTheirOwnSpeedAndTheVoFactorIsLeftOut) {
  PfParams p = quietParams();
  p.motion.vo_gain = p.motion.vo_gain_v = 1.0;  // observed, the step would set heading and speed
  p.motion.sigma_accel_unobserved = p.motion.sigma_yaw_rate_unobserved = 0.0;
  ParticleFilter pf(p);
  pf.initKnown(0.0, {0.0, 0.0, 0.3}, Eigen::Vector3d(4.0, 4.0, 0.01).asDiagonal(), 12.0, 500);
  const Particles before = pf.particles();
  OdometryStep jump{2.0, 97.0, 1.2};  // 97 m and 1.2 rad in 2 s: VO back at its origin
  jump.observed = false;
  pf.predict(2.0, jump);
  const Particles& after = pf.particles();
  for (std::size_t i = 0; i < after.size(); ++i) {
    EXPECT_NEAR(after.theta[i], before.theta[i], 1e-12);
    EXPECT_NEAR(after.v[i], 12.0, 1e-12);
    EXPECT_NEAR(after.x[i], before.x[i] + 24.0 * std::cos(before.theta[i]), 1e-9);
    EXPECT_NEAR(after.y[i], before.y[i] + 24.0 * std::sin(before.theta[i]), 1e-9);
  }
  const std::vector<double> w = pf.weights();
  for (double wi : w) EXPECT_NEAR(wi, 1.0 / 500.0, 1e-12);  // no VO factor: the weights stay equal
  const Particles unobserved = after;
  jump.observed = true;  // the same step observed: it sets the heading change and the speed
  pf.predict(4.0, jump);
  EXPECT_NEAR(pf.particles().theta[0], unobserved.theta[0] + 1.2, 1e-9);
  EXPECT_NEAR(pf.particles().v[0], 48.5, 1e-9);
}

// Across an unobserved step the spread is physical: speed sd = sigma_accel dt, heading sd =
// sigma_yaw_rate dt (a 5 s gap at 15 m/s: 5 m/s and 0.5 rad with the defaults).
TEST(PfUnobservedStep, TheSpreadGrowsWithThePhysicalRates) {
  PfParams p;
  ParticleFilter pf(p);
  pf.initKnown(0.0, {0.0, 0.0, 0.0}, Eigen::Vector3d(1e-6, 1e-6, 1e-8).asDiagonal(), 15.0, 20000);
  OdometryStep gap{5.0, 0.0, 0.0};
  gap.observed = false;
  pf.predict(5.0, gap);
  const Particles& P = pf.particles();
  double mv = 0, mt = 0, vv = 0, vt = 0;
  for (std::size_t i = 0; i < P.size(); ++i) mv += P.v[i] / P.size(), mt += P.theta[i] / P.size();
  for (std::size_t i = 0; i < P.size(); ++i) {
    vv += (P.v[i] - mv) * (P.v[i] - mv) / P.size();
    vt += (P.theta[i] - mt) * (P.theta[i] - mt) / P.size();
  }
  EXPECT_NEAR(mv, 15.0, 0.1);
  EXPECT_NEAR(std::sqrt(vv), p.motion.sigma_accel_unobserved * 5.0, 0.1);
  EXPECT_NEAR(std::sqrt(vt), p.motion.sigma_yaw_rate_unobserved * 5.0, 0.01);
}
