// Known-answer tests of the particle filter's pieces: motion model moments, resampling,
// KLD bound, ancestry, mode tracking, TUM output.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include "satloc/pf/ancestry.h"
#include "satloc/pf/estimate.h"
#include "satloc/pf/motion.h"
#include "satloc/pf/resampling.h"
#include "satloc/pf/localizer.h"
#include "satloc/pf/trajectory_io.h"

using namespace satloc::pf;

TEST(PfMotion, MeanAndVarianceMatchTheAnalyticOnes) {
  MotionParams p;
  p.sigma_theta_rad = 0.2;
  p.sigma_v_mps = 0.5;
  p.vo_gain = 1.0;
  const OdometryStep step{0.1, 1.0, 0.05};
  const double theta0 = 0.7, mu_t = theta0 + 0.05, mu_v = 10.0, s2 = p.sigma_theta_rad * p.sigma_theta_rad;
  // theta' ~ N(mu_t, s2), v' ~ N(mu_v, sv^2) independent; x' = dt v' cos(theta').
  const double ex = step.dt * mu_v * std::cos(mu_t) * std::exp(-s2 / 2);
  const double ecos2 = 0.5 * (1 + std::cos(2 * mu_t) * std::exp(-2 * s2));
  const double vx = step.dt * step.dt * (mu_v * mu_v + 0.25) * ecos2 - ex * ex;
  const double ey = step.dt * mu_v * std::sin(mu_t) * std::exp(-s2 / 2);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n;
  const int N = 200000;
  double sx = 0, sxx = 0, sy = 0, st = 0, stt = 0, sv = 0, svv = 0;
  for (int i = 0; i < N; ++i) {
    double x = 0, y = 0, t = theta0, v = 3.0, s = 1.0;  // v is replaced by the VO speed at gain 1
    predictOne(&x, &y, &t, &v, &s, step, p, n(rng), n(rng), 0.0);
    sx += x, sxx += x * x, sy += y, st += t, stt += t * t, sv += v, svv += v * v;
  }
  const double mx = sx / N, mt = st / N, mv = sv / N;
  EXPECT_NEAR(mx, ex, 4 * std::sqrt(vx / N));
  EXPECT_NEAR(sy / N, ey, 0.002);
  EXPECT_NEAR(sxx / N - mx * mx, vx, 0.02 * vx);
  EXPECT_NEAR(mt, mu_t, 4 * std::sqrt(s2 / N));
  EXPECT_NEAR(stt / N - mt * mt, s2, 0.02 * s2);
  EXPECT_NEAR(mv, mu_v, 4 * 0.5 / std::sqrt(N));
  EXPECT_NEAR(svv / N - mv * mv, 0.25, 0.02 * 0.25);
}

TEST(PfMotion, NoiseGrowsWithTheSquareRootOfTheInterval) {
  MotionParams p;
  p.sigma_theta_rad = 0.1;
  p.sigma_v_mps = 1.0;
  p.nominal_dt_s = 0.1;
  // A VO gap of 0.4 s: four nominal frames, so the variances are four times larger.
  double x = 0, y = 0, t = 0.3, v = 0, s = 1.0;
  predictOne(&x, &y, &t, &v, &s, OdometryStep{0.4, 4.0, 0.2}, p, 1.0, -1.0, 0.0);
  EXPECT_NEAR(t, 0.3 + 0.2 + 2.0 * 0.1, 1e-12);
  EXPECT_NEAR(v, 10.0 - 2.0 * 1.0, 1e-12);
  EXPECT_NEAR(x, 0.4 * 8.0 * std::cos(0.7), 1e-12);
}

TEST(PfMotion, RandomWalkKeepsTheSpeedAtGainZero) {
  MotionParams p;
  p.sigma_theta_rad = 0.0;
  p.sigma_v_mps = 0.0;
  p.vo_gain = 0.0;
  p.vo_gain_v = 0.0;
  double x = 1, y = 2, t = M_PI / 2, v = 4.0, s = 1.0;
  predictOne(&x, &y, &t, &v, &s, OdometryStep{0.5, 10.0, 1.0}, p, 0.0, 0.0, 0.0);
  EXPECT_DOUBLE_EQ(v, 4.0);
  EXPECT_NEAR(x, 1.0, 1e-12);
  EXPECT_NEAR(y, 4.0, 1e-12);
  EXPECT_DOUBLE_EQ(t, M_PI / 2);
}

TEST(PfMotion, UntrustedStepNamesEachLimitAndTrustsTheRest) {
  const StepLimits limits;  // 1 s, 70 m/s, 3 rad/s
  EXPECT_EQ(untrustedStep({0.1, 1.5, 0.02, true}, false, limits), "");
  EXPECT_EQ(untrustedStep({0.1, 1.5, 0.02, true}, true, limits), "visual_odometry restarted");
  EXPECT_NE(untrustedStep({1.2, 15.0, 0.0, true}, false, limits).find("~max_vo_step"), std::string::npos);
  EXPECT_NE(untrustedStep({0.1, -7.5, 0.0, true}, false, limits).find("~max_vo_speed"), std::string::npos);
  EXPECT_NE(untrustedStep({0.1, 1.5, -0.31, true}, false, limits).find("~max_vo_yaw_rate"), std::string::npos);
  const double nan = std::nan("");
  EXPECT_NE(untrustedStep({0.1, nan, 0.0, true}, false, limits).find("not finite"), std::string::npos);
  EXPECT_NE(untrustedStep({0.1, 1.5, nan, true}, false, limits).find("not finite"), std::string::npos);
  // Just under each limit the step is trusted: 6.99 m and 0.299 rad in 0.1 s, a gap of 1 s.
  EXPECT_EQ(untrustedStep({0.1, 6.99, 0.299, true}, false, limits), "");
  EXPECT_EQ(untrustedStep({1.0, 10.0, 0.0, true}, false, limits), "");
}

TEST(PfResampling, LowVarianceIsUnbiased) {
  const std::vector<double> w = {0.1, 0.25, 0.05, 0.4, 0.2, 0.0};
  const std::size_t count = 37;
  std::mt19937_64 rng(3);
  std::vector<double> total(w.size(), 0.0);
  const int trials = 4000;
  for (int t = 0; t < trials; ++t) {
    std::vector<int> children(w.size(), 0);
    for (int32_t j : lowVarianceResample(w, count, rng)) ++children[j];
    for (std::size_t i = 0; i < w.size(); ++i) {
      // Systematic resampling: floor or ceil of count * w_i children.
      EXPECT_GE(children[i], std::floor(count * w[i]) - 1e-9);
      EXPECT_LE(children[i], std::ceil(count * w[i]) + 1e-9);
      total[i] += children[i];
    }
  }
  for (std::size_t i = 0; i < w.size(); ++i) EXPECT_NEAR(total[i] / trials, count * w[i], 0.03) << i;
  EXPECT_EQ(total[5], 0.0);
}

TEST(PfResampling, EssAndNormalization) {
  EXPECT_NEAR(effectiveSampleSize(std::vector<double>(10, -5.0)), 10.0, 1e-9);
  // Weights 3:1 -> ESS = 1 / (0.75^2 + 0.25^2) = 1.6.
  EXPECT_NEAR(effectiveSampleSize({std::log(3.0) - 900, -900.0}), 1.6, 1e-9);
  double log_sum = 0;
  const auto w = normalizedWeights({std::log(1.0), std::log(3.0)}, &log_sum);
  EXPECT_NEAR(w[1], 0.75, 1e-12);
  EXPECT_NEAR(log_sum, std::log(4.0), 1e-12);
}

TEST(PfResampling, KldBoundMatchesTheChiSquareQuantile) {
  // chi2 quantile 0.99 with 100 degrees of freedom: 135.807; n = q / (2 epsilon).
  EXPECT_NEAR(kldParticleCount(101, 0.02, 2.3263), 135.807 / 0.04, 0.005 * 135.807 / 0.04);
  // 10 degrees of freedom: 23.209.
  EXPECT_NEAR(kldParticleCount(11, 0.05, 2.3263), 23.209 / 0.1, 0.01 * 23.209 / 0.1);
  EXPECT_LT(kldParticleCount(10, 0.05, 2.33), kldParticleCount(1000, 0.05, 2.33));
}

namespace {
Particles frameOf(const std::vector<double>& xs) {
  Particles p;
  p.resize(xs.size());
  for (std::size_t i = 0; i < xs.size(); ++i) p.x[i] = xs[i], p.y[i] = -xs[i], p.theta[i] = 0.01 * xs[i];
  return p;
}
}  // namespace

TEST(PfAncestry, BacktrackReturnsTheLineageAndSurvivesPruning) {
  Ancestry a;
  // Frame states encode (frame, index) as 10 * frame + index.
  a.addFrame(0.0, frameOf({0, 1, 2, 3}), {-1, -1, -1, -1});
  a.addFrame(0.1, frameOf({10, 11, 12, 13}), {2, 2, 0, 3});
  a.addFrame(0.2, frameOf({20, 21, 22, 23}), {1, 3, 0, 0});
  a.addFrame(0.3, frameOf({30, 31, 32, 33}), {0, 0, 2, -1});
  const auto check = [&](std::size_t index, const std::vector<double>& xs) {
    const auto path = a.backtrack(index);
    ASSERT_EQ(path.size(), xs.size());
    for (std::size_t k = 0; k < xs.size(); ++k) {
      EXPECT_FLOAT_EQ(path[k].second.x, xs[k]);
      EXPECT_FLOAT_EQ(path[k].second.y, -xs[k]);
      EXPECT_NEAR(path[k].first, 0.1 * (4 - xs.size() + k), 1e-12);
    }
  };
  check(0, {2, 11, 20, 30});
  check(2, {2, 10, 22, 32});
  check(3, {33});  // a recovery particle: its lineage starts at the last frame
  const std::size_t before = a.bytes();
  a.prune();
  EXPECT_LT(a.bytes(), before);
  EXPECT_EQ(a.particlesIn(0), 1u);  // coalesced: only particle 2 of frame 0 has descendants
  EXPECT_EQ(a.particlesIn(3), 4u);
  check(0, {2, 11, 20, 30});
  check(1, {2, 11, 20, 31});
  check(2, {2, 10, 22, 32});
  check(3, {33});
  a.addFrame(0.4, frameOf({40, 41}), {2, 1});
  a.prune();
  EXPECT_EQ(a.backtrack(0).size(), 5u);
  EXPECT_FLOAT_EQ(a.backtrack(0)[2].second.x, 22);
  EXPECT_FLOAT_EQ(a.backtrack(1)[3].second.x, 31);
}

TEST(PfEstimate, ModesAreTheWeightedClusters) {
  Particles p;
  p.resize(4);
  const double xs[] = {0, 1, 50, 51}, ws[] = {0.1, 0.3, 0.3, 0.3};
  for (int i = 0; i < 4; ++i) p.x[i] = xs[i], p.y[i] = 0, p.theta[i] = 0;
  const auto modes = extractModes(p, {ws, ws + 4}, ModeParams{});
  ASSERT_EQ(modes.size(), 2u);
  EXPECT_NEAR(modes[0].weight, 0.6, 1e-12);
  EXPECT_NEAR(modes[0].mean.x, 50.5, 1e-12);
  EXPECT_NEAR(modes[1].mean.x, 0.75, 1e-12);
  EXPECT_NEAR(modes[1].covariance(0, 0), (0.1 * 0.75 * 0.75 + 0.3 * 0.25 * 0.25) / 0.4, 1e-12);
}

TEST(PfEstimate, TrackerSwitchesOnlyAfterASustainedLead) {
  ModeParams mp;
  mp.switch_ratio = 2.0;
  mp.switch_frames = 3;
  ModeTracker tracker(mp);
  const auto mode = [](double x, double w) { Mode m; m.mean = {x, 0, 0}; m.weight = w; return m; };
  const OdometryStep still{0.1, 0.0, 0.0};
  tracker.update(still, {mode(0, 0.6), mode(30, 0.4)});
  EXPECT_NEAR(tracker.pose().x, 0.0, 1e-9);
  // Alternating near-ties: no jump.
  for (int k = 0; k < 6; ++k) {
    tracker.update(still, k % 2 ? std::vector<Mode>{mode(0, 0.45), mode(30, 0.55)}
                                : std::vector<Mode>{mode(30, 0.7), mode(0, 0.3)});
    EXPECT_NEAR(tracker.pose().x, 0.0, 0.5);
  }
  EXPECT_EQ(tracker.switches(), 0);
  // A sustained 4:1 lead of the other mode: switch on the third frame.
  tracker.update(still, {mode(30, 0.8), mode(0, 0.2)});
  tracker.update(still, {mode(30, 0.8), mode(0, 0.2)});
  EXPECT_NEAR(tracker.pose().x, 0.0, 0.5);
  tracker.update(still, {mode(30, 0.8), mode(0, 0.2)});
  EXPECT_NEAR(tracker.pose().x, 30.0, 0.5);
  EXPECT_EQ(tracker.switches(), 1);
}

TEST(PfEstimate, TrackerFollowsTheOdometry) {
  ModeTracker tracker;
  Mode m;
  m.mean = {0, 0, M_PI / 2};
  m.weight = 1;
  tracker.update(OdometryStep{0.1, 0, 0}, {m});
  tracker.update(OdometryStep{0.1, 2.0, 0}, {});  // no mode this frame: prediction only
  EXPECT_NEAR(tracker.pose().x, 0.0, 1e-9);
  EXPECT_NEAR(tracker.pose().y, 2.0, 1e-9);
  EXPECT_GT(tracker.covariance()(1, 1), 0.3 * 0.3);
}

TEST(PfTrajectory, TumIsWrittenAtomically) {
  const std::string path = ::testing::TempDir() + "/pf_test.tum";
  writeTumAtomic(path, {{1.5, Pose2{1, 2, M_PI / 2}}, {1.6, Pose2{3, 4, 0}}});
  std::ifstream in(path);
  double t, x, y, z, qx, qy, qz, qw;
  ASSERT_TRUE(in >> t >> x >> y >> z >> qx >> qy >> qz >> qw);
  EXPECT_DOUBLE_EQ(t, 1.5);
  EXPECT_DOUBLE_EQ(y, 2);
  EXPECT_NEAR(qz, std::sqrt(0.5), 1e-9);
  EXPECT_NEAR(qw, std::sqrt(0.5), 1e-9);
  ASSERT_TRUE(in >> t >> x >> y >> z >> qx >> qy >> qz >> qw);
  EXPECT_DOUBLE_EQ(x, 3);
  EXPECT_FALSE(in >> t);
  EXPECT_THROW(writeTumAtomic("/nonexistent-folder/x.tum", {}), std::runtime_error);
  std::remove(path.c_str());
}

TEST(PfLocalizer, UnknownStartSpeedComesFromTheFirstVoStep) {
  LocalizerParams params;
  params.pf.motion.sigma_theta_rad = 0.0;
  params.pf.motion.sigma_v_mps = 0.0;
  params.pf.motion.vo_gain_v = 0.0;  // a speed memory: the start speed would persist
  Localizer loc(params);
  loc.initKnown(0.0, Pose2{0.0, 0.0, 0.0}, Eigen::Matrix3d::Identity() * 1e-6, -1.0, 50);
  FrameInput in;
  in.stamp = 0.1;
  in.step = OdometryStep{0.1, 1.5, 0.0};
  loc.update(in);
  for (double v : loc.filter().particles().v) EXPECT_DOUBLE_EQ(v, 15.0);
  // The second step keeps the particles' own speed (gain 0), not the VO's.
  in.stamp = 0.2;
  in.step = OdometryStep{0.1, 2.0, 0.0};
  loc.update(in);
  for (double v : loc.filter().particles().v) EXPECT_DOUBLE_EQ(v, 15.0);
  EXPECT_NEAR(loc.online().x, 3.0, 0.05);
}

TEST(PfLocalizer, StartSpeedSkipsAStepAcrossAGap) {
  LocalizerParams params;
  params.pf.motion.sigma_theta_rad = 0.0;
  params.pf.motion.sigma_v_mps = 0.0;
  params.pf.motion.vo_gain_v = 0.0;
  Localizer loc(params);
  loc.initKnown(0.0, Pose2{0.0, 0.0, 0.0}, Eigen::Matrix3d::Identity() * 1e-6, -1.0, 20);
  FrameInput in;
  in.stamp = 30.0;  // 30 s and 100 m later: 3.3 m/s on average, not the car's speed
  in.step = OdometryStep{30.0, 100.0, 0.0};
  loc.update(in);
  in.stamp = 30.1;
  in.step = OdometryStep{0.1, 1.2, 0.0};
  loc.update(in);
  for (double v : loc.filter().particles().v) EXPECT_DOUBLE_EQ(v, 12.0);
}
