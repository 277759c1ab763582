// Known-answer tests of the particle filter as a whole: the sparse chamfer cost on a
// synthetic map, a 1D corridor with a landmark whose posterior is known in closed form,
// global initialization converging on a synthetic road map, recovery, off-map particles,
// bad input and determinism.
#include <gtest/gtest.h>

#include <opencv2/core/utility.hpp>

#include <cmath>
#include <random>

#include "satloc/pf/localizer.h"
#include "satloc/pf/synthetic.h"

using namespace satloc::pf;

namespace {


std::shared_ptr<const PfMap> mapOf(const SyntheticWorld& w) {
  return std::make_shared<const PfMap>(buildPfMap(w.grid, w.road, w.features, satloc::maps::LayerParams{}));
}

}  // namespace

TEST(PfChamfer, LowestAtTheTruePose) {
  const SyntheticWorld world = makeSyntheticWorld(SyntheticWorldParams{});
  ParticleFilter pf(PfParams{});
  pf.setMap(mapOf(world));
  const Pose2 truth{world.road_x[1] + 0.4, world.road_y[0] + 20.3, M_PI / 2 + 0.02};
  std::mt19937_64 rng(5);
  TopViewParams exact;
  exact.keep = 1.0, exact.outliers = 0.0, exact.jitter_m = 0.0;
  const auto clean = syntheticTopView(world, truth, exact, rng);
  const auto noisy = syntheticTopView(world, truth, TopViewParams{}, rng);
  ASSERT_GT(clean.size(), 100u);
  // Feature cells placed at the true pose fall on the features: I_MDT is 0 there.
  EXPECT_NEAR(pf.chamferCost(truth, clean), 0.0, 0.005);
  for (const auto* points : {&clean, &noisy}) {
    double best = 1e9;
    Pose2 arg;
    for (double dx = -3; dx <= 3.01; dx += 0.25) {
      for (double dy = -3; dy <= 3.01; dy += 0.25) {
        for (double dt = -0.1; dt <= 0.101; dt += 0.025) {
          const Pose2 p{truth.x + dx, truth.y + dy, truth.theta + dt};
          const double c = pf.chamferCost(p, *points);
          if (c < best) best = c, arg = p;
        }
      }
    }
    EXPECT_NEAR(arg.x, truth.x, 0.26);
    EXPECT_NEAR(arg.y, truth.y, 0.26);
    EXPECT_NEAR(arg.theta, truth.theta, 0.026);
    EXPECT_LE(pf.chamferCost(truth, *points), best + 0.01);
  }
  // Far off the road the cost is high; off the map it is C_max (C/C_max = 1).
  EXPECT_GT(pf.chamferCost({truth.x + 30, truth.y, truth.theta}, clean), 0.2);
  EXPECT_NEAR(pf.chamferCost({1e4, 1e4, 0.0}, clean), 1.0, 1e-6);
}

// The one-sided chamfer favours feature-dense places for any view; chamfer_background
// compares the view with the same footprint's lattice. Map (100 x 50 m at 0.25 m, I_MDT clipped
// at 2 m): one line y = 25 m for x in [10, 45] m, and stripes every half metre (x mod 0.5 < 0.25) over
// x in [60, 100] m, y in [15, 35] m. The view: 31 points on its centre line (x 0..30 m, y 0) and
// 40 noise points 3 m to either side. At the truth (10, 25, 0) the line points lie on the line
// (0) and the noise points beyond the clip (1): C = 40 / 71. In the stripes every point and
// every lattice point is 0.125 m from a stripe: C = 0.0625, the plain cost prefers them. The lattice (10 x 6 over
// y -2.5..2.5) at the truth: rows +-0.5 m off the line (0.25), the others beyond 1.5 m (0.75, 1):
// C_bg = 2/3, so C - C_bg < 0; in the stripes C_bg = C, so C - C_bg = 0.
TEST(PfChamfer, BackgroundRemovesTheBiasForDenseFeatures) {
  satloc::geo::GridGeometry grid;
  grid.width = 400, grid.height = 200, grid.resolution = 0.25, grid.origin = Eigen::Vector2d(0, 0);
  cv::Mat features(grid.height, grid.width, CV_8UC1, cv::Scalar(0));
  const auto pixel = [&](double x, double y) { return grid.mapToPixel(Eigen::Vector2d(x, y)); };
  for (double x = 10.0; x <= 45.0; x += 0.25) features.at<uint8_t>(static_cast<int>(pixel(x, 25.1).y()), static_cast<int>(pixel(x, 25.1).x())) = 255;
  for (int c = static_cast<int>(pixel(60, 0).x()); c < grid.width; c += 2) {
    for (int r = static_cast<int>(pixel(0, 35).y()); r < static_cast<int>(pixel(0, 15).y()); ++r) features.at<uint8_t>(r, c) = 255;
  }
  satloc::maps::LayerParams lp;
  lp.distance_max_m = 2.0;
  const auto map = std::make_shared<const PfMap>(buildPfMap(grid, cv::Mat(), features, lp));
  // The line's cells span y in [25, 25.25): a point at y 25.125 m lies on it.
  const Pose2 truth{10.0, 25.125, 0.0}, dense{62.0, 25.125, 0.0};
  std::vector<Eigen::Vector2f> view;
  for (int i = 0; i <= 30; ++i) view.emplace_back(static_cast<float>(i), 0.0f);
  for (int i = 0; i < 20; ++i) {
    view.emplace_back(5.0f + i, 3.0f);
    view.emplace_back(5.0f + i, -3.0f);
  }
  PfParams plain;
  ParticleFilter a(plain);
  a.setMap(map);
  EXPECT_NEAR(a.chamferCost(truth, view), 40.0 / 71.0, 0.01);
  EXPECT_LT(a.chamferCost(dense, view), 0.19);
  PfParams normalized;
  normalized.weight.chamfer_background = 1.0;
  ParticleFilter b(normalized);
  b.setMap(map);
  const auto lattice = ParticleFilter::chamferLattice(view);
  ASSERT_EQ(lattice.size(), 60u);
  EXPECT_NEAR(lattice.front().x(), 1.5, 1e-5);   // box x 0..30 in 10 cells: centres 1.5 .. 28.5
  EXPECT_NEAR(lattice.front().y(), -2.5, 1e-5);  // box y -3..3 in 6 cells: centres -2.5 .. 2.5
  EXPECT_NEAR(b.chamferCost(truth, view), 40.0 / 71.0 - 2.0 / 3.0, 0.02);
  EXPECT_NEAR(b.chamferCost(dense, view), 0.0, 0.05);
  EXPECT_LT(b.chamferCost(truth, view), b.chamferCost(dense, view) - 0.05);
  // The filter's weights agree: a particle at the truth outweighs one in the stripes.
  b.initParticles(0.0, [&] {
    Particles p;
    p.resize(2);
    p.x = {truth.x, dense.x}, p.y = {truth.y, dense.y}, p.theta = {0.0, 0.0}, p.v = {0.0, 0.0};
    return p;
  }());
  b.weightChamfer(view);
  EXPECT_GT(b.particles().log_weight[0], b.particles().log_weight[1]);
  PfParams bad;
  bad.weight.chamfer_background = 1.5;
  EXPECT_THROW(ParticleFilter{bad}, std::invalid_argument);
}

namespace {

// Moments k = 0, 1, 2 of exp(-n min(|t|, D) / b) over t in [-B, A] (A, B > D): the
// posterior of the corridor below, in closed form.
std::array<double, 3> corridorMoments(double n, double b, double D, double A, double B) {
  const double s = b / n, e = std::exp(-D / s), r = D / s;
  const double m0 = s * (1 - e), m1 = s * s * (1 - e * (1 + r)), m2 = 2 * s * s * s * (1 - e * (1 + r + 0.5 * r * r));
  std::array<double, 3> m;
  m[0] = 2 * m0 + e * ((A - D) + (B - D));
  m[1] = e * 0.5 * ((A * A - D * D) - (B * B - D * D));  // the Laplace part is symmetric
  m[2] = 2 * m2 + e * ((A * A * A - D * D * D) + (B * B * B - D * D * D)) / 3.0;
  (void)m1;
  return m;
}

}  // namespace

TEST(PfPosterior, CorridorWithALandmarkMatchesTheClosedForm) {
  // A 1D corridor (200 m along x, y = 0 on a row of pixel centres) with a stop line across
  // it at x = a, a uniform prior over the corridor, and a top view that sees the line under
  // the car: the likelihood is exp(-min(|x - a|, D) / (s_I C_max)), D = C_max = 10 m.
  const double res = 0.25, a = -30.0 + 0.125, D = 10.0;
  auto map = std::make_shared<PfMap>();
  map->grid.resolution = res;
  map->grid.width = 800;
  map->grid.height = 41;
  map->grid.origin = Eigen::Vector2d(-100.0, -20.5 * res);
  cv::Mat line = cv::Mat::zeros(41, 800, CV_8UC1);
  line.col(static_cast<int>(map->grid.mapToPixel(Eigen::Vector2d(a, 0)).x())).setTo(255);
  *map = buildPfMap(map->grid, cv::Mat(), line, satloc::maps::LayerParams{});
  PfParams params;
  params.weight.vo_weight = 0.0;
  params.weight.s_I = 0.1;  // b = s_I C_max = 1 m
  params.motion.sigma_theta_rad = params.motion.sigma_v_mps = 0.0;
  params.resample.ess_fraction = 0.0;  // keep the importance weights of frame 1
  params.keep_ancestry = false;
  ParticleFilter pf(params);
  pf.setMap(map);
  const std::size_t N = 200000;
  const double lo = -99.8, hi = 99.8;
  Particles prior;
  prior.resize(N);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> uniform(lo, hi);
  for (std::size_t i = 0; i < N; ++i) prior.x[i] = uniform(rng), prior.y[i] = prior.theta[i] = prior.v[i] = 0.0;
  pf.initParticles(0.0, prior);
  const auto moments = [&](double shift) {
    const auto w = pf.weights();
    double m = 0, q = 0, sq = 0;
    for (std::size_t i = 0; i < w.size(); ++i) {
      const double t = pf.particles().x[i] - shift - a;
      m += w[i] * t, q += w[i] * t * t, sq += w[i] * w[i];
    }
    return std::array<double, 3>{m, q - m * m, 1.0 / sq};
  };
  // Resampled children are copies: the independent samples behind frame 2 are at most the
  // effective sample size of frame 1.
  double ess_limit = 1e18;
  const auto check = [&](double n, double shift) {
    const auto c = corridorMoments(n, 1.0, D, hi - a, a - lo);
    const double mean = c[1] / c[0], var = c[2] / c[0] - mean * mean;
    const auto got = moments(shift);
    const double se = std::sqrt(var / std::min(got[2], ess_limit));
    EXPECT_NEAR(got[0], mean, 4 * se + 0.01) << "frame " << n;
    EXPECT_NEAR(got[1], var, 0.08 * var) << "frame " << n;
  };
  pf.predict(0.1, OdometryStep{0.1, 0.0, 0.0});
  pf.weightChamfer({Eigen::Vector2f(0, 0)});
  pf.finishFrame();
  check(1, 0.0);
  ess_limit = moments(0.0)[2];
  // Frame 2: resample, drive 5 m east (noise-free VO), see the line 5 m behind: the
  // posterior over the start position is the square of the first likelihood.
  PfParams resampling = params;
  resampling.resample.ess_fraction = 1.0;
  pf.setParams(resampling);
  pf.predict(0.2, OdometryStep{0.1, 0.0, 0.0});
  pf.finishFrame();
  ASSERT_TRUE(pf.stats().resampled);
  pf.setParams(params);
  pf.predict(0.3, OdometryStep{0.1, 5.0, 0.0});
  pf.weightChamfer({Eigen::Vector2f(-5, 0)});
  pf.finishFrame();
  check(2, 5.0);
}

namespace {

double maxFrom(const std::vector<double>& v, std::size_t from) {
  double m = 0;
  for (std::size_t k = from; k < v.size(); ++k) m = std::max(m, v[k]);
  return m;
}

double rmsFrom(const std::vector<double>& v, std::size_t from) {
  double sq = 0;
  for (std::size_t k = from; k < v.size(); ++k) sq += v[k] * v[k];
  return v.size() > from ? std::sqrt(sq / static_cast<double>(v.size() - from)) : 0.0;
}

}  // namespace

TEST(PfTracking, KnownInitFollowsTheDriveWhereVoDrifts) {
  const SyntheticRun r = runSyntheticDrive(SyntheticWorldParams{}, LocalizerParams{}, false, 2000);
  ASSERT_GT(r.online_err_m.size(), 100u);
  EXPECT_GT(r.vo_final_err_m, 8.0);  // the test is worth something only if VO alone drifts
  EXPECT_LT(maxFrom(r.online_err_m, 30), 1.0);
  EXPECT_LT(maxFrom(r.online_heading_err_rad, 30), 0.03);
  ASSERT_EQ(r.smoothed_err_m.size(), r.online_err_m.size() + 1);
  // The smoothed path is one particle's lineage: it carries the proposal's noise, so its
  // single-frame errors exceed the online estimate's, its RMS does not.
  EXPECT_LT(maxFrom(r.smoothed_err_m, 10), 1.5);
  EXPECT_LT(rmsFrom(r.smoothed_err_m, 10), 0.5);
  EXPECT_LT(rmsFrom(r.online_err_m, 10), 0.5);
  EXPECT_EQ(r.recovery_particles, 0);
}

TEST(PfTracking, VoAloneThroughTheFilterDrifts) {
  // Ablation: without the chamfer and road factors nothing corrects VO's heading bias.
  LocalizerParams lp;
  lp.pf.weight.chamfer_weight = 0.0;
  lp.pf.weight.road_weight = 0.0;
  const SyntheticRun r = runSyntheticDrive(SyntheticWorldParams{}, lp, false, 2000);
  EXPECT_GT(r.online_err_m.back(), 5.0);
}

TEST(PfTracking, GlobalInitConvergesOnASyntheticRoadMap) {
  // 50k particles uniform over the road mask with uniform heading, as in global mode;
  // KLD shrinks the set once it has converged. Four worlds and drives (seeds 1 to 4).
  LocalizerParams lp;
  lp.pf.resample.kld = true;
  lp.pf.resample.min_particles = 500;
  lp.pf.resample.max_particles = 50000;
  lp.pf.weight.max_chamfer_points = 200;
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    SyntheticWorldParams wp;
    wp.seed = seed;
    const SyntheticRun r = runSyntheticDrive(wp, lp, true, 50000);
    ASSERT_GT(r.online_err_m.size(), 100u);
    const std::size_t n = r.online_err_m.size();
    EXPECT_LT(r.converged_after_frames, n / 3) << "seed " << seed;  // within the first 4.5 s
    EXPECT_LT(maxFrom(r.online_err_m, n / 3), 1.0) << "seed " << seed;
    EXPECT_LT(maxFrom(r.online_heading_err_rad, n / 3), 0.03) << "seed " << seed;
    EXPECT_LT(maxFrom(r.smoothed_err_m, n / 3), 1.5) << "seed " << seed;
    EXPECT_LT(rmsFrom(r.smoothed_err_m, n / 3), 0.5) << "seed " << seed;
    EXPECT_LT(r.final_count, 2000u) << "seed " << seed;  // KLD shrank the set after convergence
  }
}
