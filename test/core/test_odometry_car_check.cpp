// Steps a car can make (odometry/car_check.h): known answers of check_car_step, and the
// pipeline rejecting rendered steps that slide sideways or jump forward, while it keeps
// ordinary driving, a turn at 45 deg/s and a standstill.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "satloc/odometry/car_check.h"
#include "satloc/odometry/stereo_odometry.h"
#include "test_odometry_render.h"

namespace odo = satloc::odometry;
using satloc_test::bumblebee2;
using satloc_test::corridor_scene;
using satloc_test::increment;
using satloc_test::render_pair;

namespace {

const double kNoPrevious = std::numeric_limits<double>::quiet_NaN();

// base_link step: dx forward, dy left, yaw (rad).
Eigen::Isometry3d base_step(double dx, double dy, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(dx, dy, 0.0);
  return T;
}

odo::Matrix6d sigmas(double xy_m, double yaw_rad) {
  odo::Vector6d d;
  d << xy_m * xy_m, xy_m * xy_m, xy_m * xy_m, 1e-6, 1e-6, yaw_rad * yaw_rad;
  return d.asDiagonal();
}

// The camera (x right, y down, z forward) in base_link (x forward, y left, z up), 1.2 m up and
// `ahead` m forward. The rendered rig turns about the camera itself, so only a base_link right
// under it moves along its heading; 1.5 m behind, the same turn at 45 deg/s slides it sideways
// by 1.2 m/s, which the check rightly calls no car's motion.
Eigen::Isometry3d base_from_camera(double ahead = 0.0) {
  Eigen::Isometry3d B = Eigen::Isometry3d::Identity();
  B.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  B.translation() = Eigen::Vector3d(ahead, 0.0, 1.2);
  return B;
}

odo::CarLimits on() {
  odo::CarLimits limits;  // 0.5 m/s slip, 5 m radius, 0.05 rad/s slack, [-8, 5] m/s^2, 3 sigma
  limits.enabled = true;  // off by default until the worlds sweep has judged it
  return limits;
}

odo::OdometryParams checked() {
  odo::OdometryParams p;
  p.car = on();
  p.agreement_chi2 = 22.46;
  return p;
}

}  // namespace

TEST(CarCheck, KnownAnswersOfEachLimit) {
  odo::CarLimits limits = on();
  limits.step_noise_floor_m = limits.yaw_noise_floor_rad = 0.0;  // the step's own sigmas alone
  const odo::Matrix6d tight = sigmas(0.001, 1e-4);
  // 10 m/s straight on, from 10 m/s: fine.
  odo::CarCheck c = odo::check_car_step(base_step(1.0, 0.0, 0.0), tight, 0.1, 10.0, limits);
  EXPECT_TRUE(c.ok) << c.reason;
  EXPECT_NEAR(c.speed_mps, 10.0, 1e-9);
  EXPECT_NEAR(c.accel_mps2, 0.0, 1e-9);
  // 0.08 m sideways in 0.1 s: 0.8 m/s of slip.
  c = odo::check_car_step(base_step(1.0, 0.08, 0.0), tight, 0.1, 10.0, limits);
  EXPECT_FALSE(c.ok);
  EXPECT_NEAR(c.slip_mps, 0.8, 1e-9);
  EXPECT_NE(c.reason.find("sideways slip"), std::string::npos) << c.reason;
  // ... unless the step is that unsure: sigma 0.02 m a step is 0.2 m/s, 3 sigma 0.6 m/s.
  EXPECT_TRUE(odo::check_car_step(base_step(1.0, 0.08, 0.0), sigmas(0.02, 1e-4), 0.1, 10.0, limits).ok);
  // 45 deg/s at 10 m/s (a 12.7 m radius): fine; 45 deg/s at 1 m/s (a 1.3 m radius): no car.
  const double yaw45 = 0.25 * M_PI * 0.1;
  EXPECT_TRUE(odo::check_car_step(base_step(1.0, 0.0, yaw45), tight, 0.1, 10.0, limits).ok);
  c = odo::check_car_step(base_step(0.1, 0.0, yaw45), tight, 0.1, 1.0, limits);
  EXPECT_FALSE(c.ok);
  EXPECT_NEAR(c.yaw_rate_rad_s, 0.25 * M_PI, 1e-9);
  EXPECT_NE(c.reason.find("yaw rate"), std::string::npos) << c.reason;
  // 90 deg/s at 30 m/s: beyond any speed's 60 deg/s.
  EXPECT_FALSE(odo::check_car_step(base_step(3.0, 0.0, 0.5 * M_PI * 0.1), tight, 0.1, 30.0, limits).ok);
  // A standstill that seems to turn by 0.02 rad/s: within the slack.
  EXPECT_TRUE(odo::check_car_step(base_step(0.0, 0.0, 0.002), tight, 0.1, 0.0, limits).ok);
  // From 10 to 11 m/s in 0.1 s: 10 m/s^2, beyond +5; from 10 to 9.2: -8 is allowed, -12 not.
  c = odo::check_car_step(base_step(1.1, 0.0, 0.0), tight, 0.1, 10.0, limits);
  EXPECT_FALSE(c.ok);
  EXPECT_NEAR(c.accel_mps2, 10.0, 1e-6);
  EXPECT_NE(c.reason.find("acceleration"), std::string::npos) << c.reason;
  EXPECT_TRUE(odo::check_car_step(base_step(0.92, 0.0, 0.0), tight, 0.1, 10.0, limits).ok);
  EXPECT_FALSE(odo::check_car_step(base_step(0.88, 0.0, 0.0), tight, 0.1, 10.0, limits).ok);
  // Without a previous speed there is no acceleration check.
  EXPECT_TRUE(odo::check_car_step(base_step(1.1, 0.0, 0.0), tight, 0.1, kNoPrevious, limits).ok);
  odo::CarLimits off = limits;
  off.enabled = false;
  EXPECT_TRUE(odo::check_car_step(base_step(1.0, 0.5, 0.0), tight, 0.1, 10.0, off).ok);
  off.max_slip_mps = 0.0;
  EXPECT_THROW(odo::validate(off), std::invalid_argument);
}

TEST(CarCheck, TheNoiseFloorKeepsAFramesCorrectionAndRejectsGrossSteps) {
  const odo::CarLimits limits = on();  // a step sigma of at least 0.1 m
  const odo::Matrix6d claimed = sigmas(0.02, 1e-4);  // what the fit claims
  // ci_small's pair: a step 0.16 m short (14 m/s from 15.2), then its correction, 0.11 m long:
  // 2.7 m/s up in 0.1 s, 27 m/s^2, within 3 x 0.1 m / 0.1 s / 0.1 s = 30 m/s^2 of the limit.
  EXPECT_TRUE(odo::check_car_step(base_step(1.634, 0.0, 0.0), claimed, 0.1, 13.6, limits).ok);
  // A false step of 10 m, a frame from 2 m to the side: far beyond.
  EXPECT_FALSE(odo::check_car_step(base_step(11.5, 0.0, 0.0), claimed, 0.1, 15.0, limits).ok);
  EXPECT_FALSE(odo::check_car_step(base_step(1.5, 2.0, 0.0), claimed, 0.1, 15.0, limits).ok);
  odo::CarLimits bad = limits;
  bad.step_noise_floor_m = -1.0;
  EXPECT_THROW(odo::validate(bad), std::invalid_argument);
}

// Rendered frames at 10 Hz, 1 m a frame, two of them taken from elsewhere (a false step, as a
// wrong fit or a frame of another place gives): frame 5 from 1 m to the side of the road
// (10 m/s of slip), frame 9 from 1.2 m ahead (10 to 22 m/s in 0.1 s). With the vehicle set,
// both are rejected (lost: the filter's prediction bridges them, and the last good frame
// stays the reference) and the next frames are tracked at 10 m/s again.
TEST(CarCheck, ThePipelineRejectsASidewaysStepAndAJumpAndKeepsDriving) {
  const satloc_test::Scene scene = corridor_scene();
  const cv::Size size(1024, 768);
  odo::StereoOdometry vo(bumblebee2(), checked()), unchecked(bumblebee2(), checked());
  vo.set_vehicle(base_from_camera(1.5));  // straight on: the lever arm changes nothing
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  for (int k = 0; k < 12; ++k) {
    const bool slide = k == 5, jump = k == 9;
    if (k > 0) pose = pose * increment(1.0, 0.0, 0.0);
    const Eigen::Isometry3d shown = pose * increment(jump ? 1.2 : 0.0, slide ? 1.0 : 0.0, 0.0);
    const auto pair = render_pair(scene, bumblebee2(), size, shown);
    const odo::FrameResult r = vo.process(pair.first, pair.second, 0.1 * k);
    const odo::FrameResult u = unchecked.process(pair.first, pair.second, 0.1 * k);
    EXPECT_EQ(r.rejected, slide || jump) << "frame " << k << ": " << r.car.reason;
    EXPECT_EQ(r.lost, slide || jump) << "frame " << k;
    EXPECT_FALSE(u.lost) << "frame " << k;  // without the vehicle nothing is checked
    if (slide) {
      EXPECT_NE(r.car.reason.find("sideways slip"), std::string::npos) << r.car.reason;
    } else if (jump) {
      EXPECT_NE(r.car.reason.find("acceleration"), std::string::npos) << r.car.reason;
    } else if (k > 0) {
      EXPECT_NEAR(r.car.speed_mps, 10.0, 0.3) << "frame " << k;
    }
  }
  // The checked trajectory ends where the truth does; the unchecked one kept nothing false
  // either (each false frame's step is undone by the next), but it went through them.
  EXPECT_LT((vo.pose().translation() - pose.translation()).norm(), 0.1);
}

TEST(CarCheck, ATurnAt45DegreesASecondAndAStandstillAreKept) {
  const satloc_test::Scene scene = corridor_scene();
  const cv::Size size(1024, 768);
  odo::StereoOdometry vo(bumblebee2(), checked());
  vo.set_vehicle(base_from_camera());
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  for (int k = 0; k < 22; ++k) {
    // 0.6 m and 4.5 deg a frame (6 m/s, 45 deg/s: a 7.6 m radius), braking at 5 m/s^2 to a
    // stop, then standing still.
    const double speed = k <= 6 ? 6.0 : std::max(0.0, 6.0 - 0.5 * (k - 6));
    if (k > 0) pose = pose * increment(0.1 * speed, 0.0, k <= 6 ? 4.5 : 0.0);
    const auto pair = render_pair(scene, bumblebee2(), size, pose);
    const odo::FrameResult r = vo.process(pair.first, pair.second, 0.1 * k);
    EXPECT_FALSE(r.rejected) << "frame " << k << ": " << r.car.reason;
    EXPECT_FALSE(r.lost) << "frame " << k;
  }
}
