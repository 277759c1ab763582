// groundReach (include/satloc/stereo/ground_reach.h): the nearest ground a rig sees and whether
// its disparity range reaches it, on the simulator's camera presets (issue 12) by hand.
#include <gtest/gtest.h>

#include <cmath>

#include "satloc/stereo/ground_reach.h"
#include "satloc/stereo/mr_sgbm.h"

namespace satloc::stereo {
namespace {

StereoModel model(double f, double cx, double cy, double baseline) { return {f, f, cx, cy, baseline}; }

constexpr double kDeg = M_PI / 180.0;

TEST(GroundReach, KittiSeesTheGroundFromSixMetresAndSixtyFourDisparitiesReachIt) {
  // fx 718.856, cy 185.22, 0.537 m, 1.65 m high, level; the bottom row 374.
  const GroundReach r = groundReach(model(718.856, 607.19, 185.22, 0.537), {1.65, 0.0}, 374.0, 64);
  EXPECT_NEAR(r.nearest_ground_m, 1.65 * 718.856 / (374.0 - 185.22), 1e-9);  // 6.283 m
  EXPECT_NEAR(r.nearest_matched_m, 718.856 * 0.537 / 64.0, 1e-9);            // 6.032 m
  EXPECT_TRUE(r.reaches());
  EXPECT_EQ(r.disparities_needed, 64);  // 61.4 px, rounded up to 16
}

TEST(GroundReach, Hd720NeedsEightyDisparitiesForItsNearestGround) {
  // fx 900, 0.30 m, 1.5 m high, 720 rows (cy 359.5): the ground from 3.76 m, 64 px reach 4.22 m.
  const GroundReach r = groundReach(model(900.0, 639.5, 359.5, 0.30), {1.5, 0.0}, 719.0, 64);
  EXPECT_NEAR(r.nearest_ground_m, 1.5 * 900.0 / 359.5, 1e-9);
  EXPECT_FALSE(r.reaches());
  EXPECT_EQ(r.disparities_needed, 80);  // 71.9 px
  EXPECT_TRUE(groundReach(model(900.0, 639.5, 359.5, 0.30), {1.5, 0.0}, 719.0, 80).reaches());
}

TEST(GroundReach, PitchingDownBringsTheGroundNearer) {
  // wide640: fx 400, 0.20 m, 1.3 m high, 3 deg down, 480 rows (cy 239.5).
  const StereoModel m = model(400.0, 319.5, 239.5, 0.20);
  const GroundReach level = groundReach(m, {1.3, 0.0}, 479.0, 64);
  const GroundReach down = groundReach(m, {1.3, 3.0 * kDeg}, 479.0, 64);
  const double expected = 1.3 / ((479.0 - 239.5) / 400.0 * std::cos(3.0 * kDeg) + std::sin(3.0 * kDeg));
  EXPECT_NEAR(down.nearest_ground_m, expected, 1e-9);  // 2.00 m
  EXPECT_LT(down.nearest_ground_m, level.nearest_ground_m);
  EXPECT_TRUE(down.reaches());  // 64 px reach 1.25 m
}

TEST(GroundReach, ARowAboveTheHorizonSeesNoGround) {
  const GroundReach r = groundReach(model(400.0, 319.5, 239.5, 0.20), {1.3, 0.0}, 200.0, 64);
  EXPECT_EQ(r.nearest_ground_m, 0.0);
  EXPECT_TRUE(r.reaches());
  EXPECT_EQ(r.disparities_needed, 0);
}

TEST(GroundReach, BadInputsAreNamed) {
  EXPECT_THROW(groundReach(StereoModel{}, {1.5, 0.0}, 100.0, 64), StereoError);
  EXPECT_THROW(groundReach(model(400.0, 319.5, 239.5, 0.2), {0.0, 0.0}, 100.0, 64), StereoError);
  EXPECT_THROW(groundReach(model(400.0, 319.5, 239.5, 0.2), {1.3, 0.0}, 100.0, 0), StereoError);
}

}  // namespace
}  // namespace satloc::stereo
