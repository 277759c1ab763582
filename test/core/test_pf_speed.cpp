// Known-answer tests of the speed model with a per-particle VO scale factor
// (MotionParams::sigma_vo_scale): the predicted moments of s and v, the bounds of s, and a
// filter on a synthetic corridor that learns a 3 % VO scale error from the map, and the
// deferred start of the scale model (LocalizerParams::vo_scale_start_sigma_m).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "satloc/pf/localizer.h"
#include "satloc/pf/particle_filter.h"
#include "satloc/pf/synthetic.h"

using namespace satloc::pf;

TEST(PfSpeedModel, MeanAndVarianceOfTheSpeedWithTheScaleFactor) {
  // vo_gain_v 1: s' = s + sigma_s e_s, v' = s' v_obs + sigma_v e_v, so
  // E[s'] = s, Var[s'] = sigma_s^2, E[v'] = s v_obs, Var[v'] = sigma_s^2 v_obs^2 + sigma_v^2.
  MotionParams p;
  p.sigma_theta_rad = 0.0;
  p.sigma_v_mps = 0.2;
  p.vo_gain_v = 1.0;
  p.sigma_vo_scale = 0.01;
  const OdometryStep step{0.1, 1.5, 0.0};  // v_obs = 15 m/s
  const double s0 = 0.95, v_obs = 15.0;
  const double var_v = 0.01 * 0.01 * v_obs * v_obs + 0.2 * 0.2;  // 0.0625
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n;
  const int N = 200000;
  double ss = 0, sss = 0, sv = 0, svv = 0, sx = 0;
  for (int i = 0; i < N; ++i) {
    double x = 0, y = 0, t = 0, v = 3.0, s = s0;
    predictOne(&x, &y, &t, &v, &s, step, p, n(rng), n(rng), n(rng));
    ss += s, sss += s * s, sv += v, svv += v * v, sx += x;
  }
  const double ms = ss / N, mv = sv / N;
  EXPECT_NEAR(ms, s0, 4 * 0.01 / std::sqrt(N));
  EXPECT_NEAR(sss / N - ms * ms, 1e-4, 0.02 * 1e-4);
  EXPECT_NEAR(mv, s0 * v_obs, 4 * std::sqrt(var_v / N));
  EXPECT_NEAR(svv / N - mv * mv, var_v, 0.02 * var_v);
  EXPECT_NEAR(sx / N, 0.1 * s0 * v_obs, 4 * 0.1 * std::sqrt(var_v / N));
}

TEST(PfSpeedModel, TheScaleStaysWithinItsBoundsAndIsFixedWithoutItsWalk) {
  MotionParams p;
  p.sigma_v_mps = 0.0;
  p.vo_gain_v = 1.0;
  p.sigma_vo_scale = 0.1;
  double x = 0, y = 0, t = 0, v = 0, s = 1.2;
  predictOne(&x, &y, &t, &v, &s, OdometryStep{0.1, 1.0, 0.0}, p, 0.0, 0.0, 3.0);  // 1.2 + 0.3: clipped
  EXPECT_DOUBLE_EQ(s, 1.25);
  EXPECT_DOUBLE_EQ(v, 12.5);
  predictOne(&x, &y, &t, &v, &s, OdometryStep{0.1, 1.0, 0.0}, p, 0.0, 0.0, -10.0);
  EXPECT_DOUBLE_EQ(s, 0.8);
  p.sigma_vo_scale = 0.0;
  s = 0.9;
  predictOne(&x, &y, &t, &v, &s, OdometryStep{0.1, 1.0, 0.0}, p, 0.0, 0.0, 5.0);
  EXPECT_DOUBLE_EQ(s, 0.9);
  EXPECT_DOUBLE_EQ(v, 9.0);
}

TEST(PfSpeedModel, InitializationDrawsTheScaleAboutOne) {
  PfParams params;
  params.motion.sigma_vo_scale_init = 0.03;
  params.motion.vo_scale_min = 0.97;  // one std dev below 1: 15.9 % of the draws are clipped to it
  ParticleFilter pf(params);
  const std::size_t n = 100000;
  pf.initKnown(0.0, Pose2{}, Eigen::Matrix3d::Identity(), 10.0, n);
  const std::vector<double>& s = pf.particles().vo_scale;
  ASSERT_EQ(s.size(), n);
  std::size_t at_min = 0, above = 0;
  double sum_above = 0.0;
  for (double v : s) {
    EXPECT_GE(v, 0.97);
    at_min += v == 0.97;
    if (v > 1.0) ++above, sum_above += v;
  }
  EXPECT_NEAR(static_cast<double>(at_min) / n, 0.1587, 0.005);
  EXPECT_NEAR(static_cast<double>(above) / n, 0.5, 0.005);
  // The mean of the upper half of N(1, 0.03): 1 + 0.03 sqrt(2 / pi).
  EXPECT_NEAR(sum_above / above, 1.0 + 0.03 * std::sqrt(2.0 / M_PI), 0.0005);
  params.motion.sigma_vo_scale_init = 0.0;
  ParticleFilter plain(params);
  plain.initKnown(0.0, Pose2{}, Eigen::Matrix3d::Identity(), 10.0, 100);
  for (double v : plain.particles().vo_scale) EXPECT_EQ(v, 1.0);
}

namespace {

// A straight east-west corridor (one road with edge lines, dashes and patches, 400 m x 60 m),
// driven east for 30 s with a speed of 10 + 4 sin(2 pi t / 10) m/s, and VO that reads every
// step 3 % long. Returns the final position error of the weighted mean and the weighted mean
// of s over the last 5 s.
struct CorridorRun {
  double final_err_m = 0.0;
  double max_err_m = 0.0;   ///< after the first 10 s
  double mean_scale = 0.0;  ///< weighted mean s over the last 5 s
};

SyntheticWorld corridor() {
  SyntheticWorldParams wp;
  wp.width_m = 400.0, wp.height_m = 60.0, wp.roads_x = 0, wp.roads_y = 1, wp.seed = 3;
  return makeSyntheticWorld(wp);
}

std::shared_ptr<const PfMap> corridorMap(const SyntheticWorld& world) {
  return std::make_shared<const PfMap>(buildPfMap(world.grid, world.road, world.features, satloc::maps::LayerParams{}));
}

CorridorRun runCorridor(const MotionParams& motion) {
  const SyntheticWorld world = corridor();
  PfParams params;
  params.motion = motion;
  params.weight.s_I = 0.1;
  params.seed = 5;
  ParticleFilter pf(params);
  pf.setMap(corridorMap(world));
  Pose2 truth{-180.0, world.road_y[0], 0.0};
  pf.initKnown(0.0, truth, Eigen::Vector3d(0.25, 0.25, 3e-4).asDiagonal(), 10.0 * 1.03, 2000);
  std::mt19937_64 rng(9);
  TopViewParams tv;
  CorridorRun r;
  const int frames = 300;
  double scale_sum = 0.0;
  for (int k = 1; k <= frames; ++k) {
    const double t = 0.1 * k, v = 10.0 + 4.0 * std::sin(2.0 * M_PI * t / 10.0);
    truth.x += 0.1 * v;
    pf.predict(t, OdometryStep{0.1, 1.03 * 0.1 * v, 0.0});
    pf.weightChamfer(syntheticTopView(world, truth, tv, rng));
    pf.finishFrame();
    const std::vector<double> w = pf.weights();
    const Particles& P = pf.particles();
    double mx = 0, my = 0, ms = 0;
    for (std::size_t i = 0; i < P.size(); ++i) mx += w[i] * P.x[i], my += w[i] * P.y[i], ms += w[i] * P.vo_scale[i];
    r.final_err_m = std::hypot(mx - truth.x, my - truth.y);
    if (k > 100) r.max_err_m = std::max(r.max_err_m, r.final_err_m);
    if (k > frames - 50) scale_sum += ms;
  }
  r.mean_scale = scale_sum / 50.0;
  return r;
}

MotionParams trackingMotion() {
  MotionParams m;
  m.sigma_theta_rad = 0.002;
  m.sigma_v_mps = 0.3;
  m.vo_gain = 1.0;
  m.vo_gain_v = 1.0;
  return m;
}

}  // namespace

TEST(PfSpeedModel, TheMapCorrectsAThreePercentVoScaleErrorOnACorridor) {
  MotionParams m = trackingMotion();
  m.sigma_vo_scale = 0.003;
  const CorridorRun scaled = runCorridor(m);
  // The particles that survive carry s = 1 / 1.03 = 0.971 (seed 5: 0.970, max error 0.06 m).
  EXPECT_NEAR(scaled.mean_scale, 1.0 / 1.03, 0.005);
  EXPECT_LT(scaled.max_err_m, 0.5);
  EXPECT_LT(scaled.final_err_m, 0.3);
  // Without the scale factor the speed is VO's own, 3 % too fast, and only the chamfer's pull
  // holds the cloud back: it runs 6.5 m ahead by the end.
  const CorridorRun plain = runCorridor(trackingMotion());
  EXPECT_NEAR(plain.mean_scale, 1.0, 1e-9);
  EXPECT_GT(plain.max_err_m, 3.0);
}

namespace {

struct ScaleMoments {
  double mean = 0.0, sd = 0.0;
  bool all_one = true;
};

ScaleMoments scaleMoments(const std::vector<double>& s) {
  ScaleMoments m;
  for (double v : s) m.mean += v, m.all_one = m.all_one && v == 1.0;
  m.mean /= static_cast<double>(s.size());
  for (double v : s) m.sd += (v - m.mean) * (v - m.mean);
  m.sd = std::sqrt(m.sd / static_cast<double>(s.size()));
  return m;
}

}  // namespace

TEST(PfSpeedModel, TheScaleModelStartsOnceTheCloudHasConverged) {
  // The corridor of above, from a 3 m start: s stays exactly 1 until the cloud's position std
  // dev has been under 1 m for 5 frames in a row; that frame spreads s by N(0, 0.03) about 1,
  // then the walk lets the map select s = 1 / 1.03.
  const SyntheticWorld world = corridor();
  LocalizerParams lp;
  lp.pf.motion = trackingMotion();
  lp.pf.motion.sigma_vo_scale = 0.001;
  lp.pf.motion.sigma_vo_scale_init = 0.03;
  lp.pf.weight.s_I = 0.1;
  lp.pf.seed = 5;
  lp.vo_scale_start_sigma_m = 1.0;
  lp.vo_scale_start_frames = 5;
  Localizer loc(lp);
  loc.setMap(corridorMap(world));
  Pose2 truth{-180.0, world.road_y[0], 0.0};
  loc.initKnown(0.0, truth, Eigen::Vector3d(9.0, 9.0, 3e-4).asDiagonal(), 10.0 * 1.03, 2000);
  EXPECT_FALSE(loc.voScaleStarted());
  EXPECT_GT(loc.cloudSigma(), 2.0);
  std::mt19937_64 rng(9);
  int below = 0, started_at = -1;
  double scale_sum = 0.0;
  for (int k = 1; k <= 300; ++k) {
    const double t = 0.1 * k, v = 10.0 + 4.0 * std::sin(2.0 * M_PI * t / 10.0);
    truth.x += 0.1 * v;
    FrameInput in;
    in.stamp = t;
    in.step = OdometryStep{0.1, 1.03 * 0.1 * v, 0.0};
    in.top_view = syntheticTopView(world, truth, TopViewParams{}, rng);
    const bool before = loc.voScaleStarted();
    const double sigma_before = loc.cloudSigma();
    loc.update(in);
    const ScaleMoments m = scaleMoments(loc.filter().particles().vo_scale);
    if (!before) {
      // The rule counts the cloud after this frame's resampling.
      below = loc.cloudSigma() < 1.0 ? below + 1 : 0;  // the spread leaves the positions as they are
      ASSERT_EQ(loc.voScaleStarted(), below >= 5) << "frame " << k << ", cloud sd " << sigma_before;
      if (!loc.voScaleStarted()) {
        ASSERT_TRUE(m.all_one) << "frame " << k;
        ASSERT_EQ(loc.voScaleWalk(), 0.0);
      } else {
        started_at = k;
        EXPECT_NEAR(m.mean, 1.0, 0.004);
        EXPECT_NEAR(m.sd, 0.03, 0.003);
      }
    }
    if (k > 250) scale_sum += m.mean;
  }
  ASSERT_GT(started_at, 5);
  EXPECT_LT(started_at, 100);
  EXPECT_NEAR(scale_sum / 50.0, 1.0 / 1.03, 0.005);
  EXPECT_LT(std::hypot(loc.online().x - truth.x, loc.online().y - truth.y), 0.5);
}

TEST(PfSpeedModel, TheScaleModelWaitsWhileTheCloudIsWide) {
  // A bound no cloud meets: with the walk on, s stays exactly 1 and the speed is VO's own.
  const SyntheticWorld world = corridor();
  LocalizerParams lp;
  lp.pf.motion = trackingMotion();
  lp.pf.motion.sigma_vo_scale = 0.01;
  lp.pf.motion.sigma_vo_scale_init = 0.03;
  lp.vo_scale_start_sigma_m = 1e-9;
  Localizer loc(lp);
  loc.setMap(corridorMap(world));
  loc.initKnown(0.0, Pose2{-180.0, world.road_y[0], 0.0}, Eigen::Matrix3d::Identity(), 10.0, 500);
  std::mt19937_64 rng(9);
  for (int k = 1; k <= 30; ++k) {
    FrameInput in;
    in.stamp = 0.1 * k;
    in.step = OdometryStep{0.1, 1.0, 0.0};
    loc.update(in);
  }
  EXPECT_FALSE(loc.voScaleStarted());
  EXPECT_TRUE(scaleMoments(loc.filter().particles().vo_scale).all_one);
}

TEST(PfSpeedModel, TheEarlyWalkOfTheScaleFades) {
  // No map: the weights stay equal, nothing is resampled, and s is a plain random walk whose
  // std dev at tracking frame k is 0.001 + 0.009 exp(-k / 10). After K frames
  // Var[s] = sum_{k < K} sigma_k^2 (frame k + 1 moves with the walk set after frame k).
  LocalizerParams lp;
  lp.pf.motion = trackingMotion();
  lp.pf.motion.sigma_vo_scale = 0.001;
  lp.pf.motion.vo_scale_min = 0.5;
  lp.pf.motion.vo_scale_max = 1.5;
  lp.sigma_vo_scale_early = 0.01;
  lp.vo_scale_early_frames = 10.0;
  Localizer loc(lp);
  loc.initKnown(0.0, Pose2{}, Eigen::Matrix3d::Identity(), 10.0, 20000);
  const auto walk = [](int k) { return 0.001 + 0.009 * std::exp(-k / 10.0); };
  EXPECT_DOUBLE_EQ(loc.voScaleWalk(), walk(0));
  double variance = 0.0;
  for (int k = 1; k <= 20; ++k) {
    variance += walk(k - 1) * walk(k - 1);
    FrameInput in;
    in.stamp = 0.1 * k;
    in.step = OdometryStep{0.1, 1.0, 0.0};
    loc.update(in);
    ASSERT_FALSE(loc.filter().stats().resampled);
    EXPECT_NEAR(loc.voScaleWalk(), walk(k), 1e-12);
  }
  const ScaleMoments m = scaleMoments(loc.filter().particles().vo_scale);
  EXPECT_NEAR(m.mean, 1.0, 4.0 * std::sqrt(variance / 20000));
  EXPECT_NEAR(m.sd * m.sd, variance, 0.03 * variance);  // 6.2e-4, against 2e-5 for the late walk alone
}
