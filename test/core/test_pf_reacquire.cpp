// Known-answer tests of the reacquisition after a step that VO did not see
// (LocalizerParams::reacquire_vo_gain_v): the speed memory it keeps, and when it ends.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "satloc/pf/localizer.h"

using namespace satloc::pf;

namespace {

LocalizerParams reacquireParams(double reacquire_gain) {
  LocalizerParams lp;
  lp.pf.motion.sigma_theta_rad = 0.0;
  lp.pf.motion.sigma_v_mps = 0.2;
  lp.pf.motion.vo_gain_v = 1.0;
  lp.pf.motion.sigma_accel_unobserved = 1.0;
  lp.pf.weight.vo_weight = 0.0;  // no map and no VO factor: the weights stay equal
  lp.pf.seed = 3;
  lp.reacquire_vo_gain_v = reacquire_gain;
  return lp;
}

struct Moments {
  double mean = 0.0, sd = 0.0;
};

Moments speedMoments(const Localizer& loc) {
  const std::vector<double>& v = loc.filter().particles().v;
  Moments m;
  for (double x : v) m.mean += x;
  m.mean /= static_cast<double>(v.size());
  for (double x : v) m.sd += (x - m.mean) * (x - m.mean);
  m.sd = std::sqrt(m.sd / static_cast<double>(v.size()));
  return m;
}

FrameInput frame(double stamp, double dt, double dd, bool observed) {
  FrameInput in;
  in.stamp = stamp;
  in.step = OdometryStep{dt, dd, 0.0};
  in.step.observed = observed;
  return in;
}

}  // namespace

TEST(PfReacquire, TheSpeedSpreadOfAGapIsKeptWhileReacquiring) {
  // A 2 s gap spreads the speeds by N(0, (1 m/s^2 * 2 s)^2) about 10 m/s. The next frame's VO
  // says 10 m/s. Reacquiring with vo_gain_v 0: v' = v + e_v, sd sqrt(2^2 + 0.2^2) = 2.01.
  // Without it (vo_gain_v 1): v' = v_obs + e_v, sd 0.2.
  const int N = 20000;
  for (const double gain : {0.0, -1.0}) {
    Localizer loc(reacquireParams(gain));
    loc.initKnown(0.0, Pose2{}, Eigen::Matrix3d::Identity(), 10.0, N);
    EXPECT_EQ(loc.reacquiring(), gain == 0.0);  // a known start reacquires too
    loc.update(frame(2.0, 2.0, 0.0, false));
    EXPECT_NEAR(speedMoments(loc).sd, 2.0, 0.03);
    EXPECT_EQ(loc.reacquiring(), gain == 0.0);
    loc.update(frame(2.1, 0.1, 1.0, true));
    ASSERT_FALSE(loc.filter().stats().resampled);
    const Moments m = speedMoments(loc);
    const double sd = gain == 0.0 ? std::hypot(2.0, 0.2) : 0.2;
    EXPECT_NEAR(m.mean, 10.0, 4.0 * sd / std::sqrt(N)) << "reacquire_vo_gain_v " << gain;
    EXPECT_NEAR(m.sd, sd, 0.02 * sd) << "reacquire_vo_gain_v " << gain;
  }
}

TEST(PfReacquire, ReacquisitionEndsAfterItsFramesOfAConvergedCloud) {
  // A cloud far under reacquire_until_sigma_m: a known start and a gap each start the
  // reacquisition, and after reacquire_frames observed frames in a row the tracking vo_gain_v is
  // back.
  LocalizerParams lp = reacquireParams(0.0);
  lp.reacquire_until_sigma_m = 1000.0;
  lp.reacquire_frames = 7;
  Localizer loc(lp);
  loc.initKnown(0.0, Pose2{}, Eigen::Matrix3d::Identity() * 1e-4, 10.0, 500);
  double t = 0.0;
  const auto expectSevenFrames = [&](const char* what) {
    for (int k = 1; k <= 7; ++k) {
      ASSERT_TRUE(loc.reacquiring()) << what << ", frame " << k;
      EXPECT_EQ(loc.filter().params().motion.vo_gain_v, 0.0);
      EXPECT_EQ(loc.filter().params().motion.sigma_vo_scale, 0.0);
      t += 0.1;
      loc.update(frame(t, 0.1, 1.0, true));
    }
    EXPECT_FALSE(loc.reacquiring()) << what;
    EXPECT_EQ(loc.filter().params().motion.vo_gain_v, 1.0) << what;
  };
  expectSevenFrames("after the known start");
  t += 1.5;
  loc.update(frame(t, 1.5, 15.0, false));
  expectSevenFrames("after the gap");
}

TEST(PfReacquire, TheOnlineEstimateStartsOverFromTheModesAfterAGap) {
  // A 4 s gap with 2 m/s^2 of speed noise spreads the cloud along x by 16 m (sd). The tracks'
  // prediction across it is the mean speed's 40 m; after the gap the estimate is the heaviest
  // mode of the particles exactly (a fresh track), not a blend of that guess and the mode.
  LocalizerParams lp = reacquireParams(-1.0);
  lp.pf.motion.sigma_accel_unobserved = 2.0;
  lp.pf.motion.sigma_yaw_rate_unobserved = 0.0;
  Localizer loc(lp);
  loc.initKnown(0.0, Pose2{}, Eigen::Matrix3d::Identity() * 1e-2, 10.0, 5000);
  for (int k = 1; k <= 5; ++k) loc.update(frame(0.1 * k, 0.1, 1.0, true));
  loc.update(frame(4.5, 4.0, 0.0, false));
  const std::vector<Mode> modes = extractModes(loc.filter().particles(), loc.filter().weights(), ModeParams{});
  ASSERT_FALSE(modes.empty());
  EXPECT_GT(std::abs(modes[0].mean.x - 45.0), 1.0);  // the heaviest mode is not where the tracks predict
  EXPECT_NEAR(loc.online().x, modes[0].mean.x, 1e-9);
  EXPECT_NEAR(loc.online().y, modes[0].mean.y, 1e-9);
  EXPECT_EQ(loc.tracker().switches(), 0);
}
