// Synthetic known answers of the stereo module: rectified pairs made by warping one seeded
// random texture with a known disparity field, hole filling, and reprojection.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "satloc/stereo/disparity_scores.h"
#include "satloc/stereo/ground_plane.h"
#include "satloc/stereo/mr_sgbm.h"
#include "satloc/stereo/point_cloud.h"
#include "test_stereo_util.h"

using namespace satloc::stereo;

using namespace stereo_test;

TEST(MrSgbm, ConstantDisparityIsRecoveredWithinAQuarterPixel) {
  // A quarter-pixel offset, so that the sub-pixel estimate is tested too.
  const Pair pair = renderPlane({320, 240}, 12.25, 0.0, 0.0, 7);
  for (int levels : {1, 4}) {
    MrSgbm matcher(fullFrame(levels));
    const cv::Mat disp = matcher.compute(pair.left, pair.right);
    ASSERT_EQ(disp.size(), pair.left.size());
    ASSERT_EQ(disp.type(), CV_32FC1);
    const PlaneErrors e = scorePlane(disp, 12.25, 0.0, 0.0, 8);
    EXPECT_GT(e.density, 0.98) << "levels " << levels;
    EXPECT_GT(e.within_quarter, 0.99) << "levels " << levels;
    EXPECT_EQ(e.within_half, 1.0) << "levels " << levels;
  }
}

TEST(MrSgbm, SlantedPlaneIsRecoveredWithinAQuarterPixel) {
  // A plane from 6 px (top left) to about 21 px (bottom right), like a road seen ahead.
  // OpenCV's parabolic sub-pixel fit pulls disparities toward whole pixels by up to about
  // 0.3 px near half-pixel values, so a few per cent of the pixels of a plane, which passes
  // through every fraction, exceed 0.25 px; none may exceed 0.5 px.
  const double a = 6.0, b = 0.02, c = 0.035;
  const Pair pair = renderPlane({320, 240}, a, b, c, 11);
  MrSgbm matcher(fullFrame(4));
  const PlaneErrors e = scorePlane(matcher.compute(pair.left, pair.right), a, b, c, 8);
  EXPECT_GT(e.density, 0.97);
  EXPECT_LT(e.median_abs, 0.15);
  EXPECT_GT(e.within_quarter, 0.90);
  EXPECT_GT(e.within_half, 0.995);
}

TEST(FillHoles, AMaskedRegionTakesTwiceTheCoarseDisparity) {
  cv::Mat fine(40, 60, CV_32FC1, cv::Scalar(10.0f));
  const cv::Rect hole(20, 10, 16, 12);
  fine(hole).setTo(kInvalidDisparity);
  // The coarse level sees the same surface at half the resolution: 5.25 px there is 10.5 here.
  const cv::Mat coarse(20, 30, CV_32FC1, cv::Scalar(5.25f));
  fillHolesFromCoarser(fine, coarse, 1.0);
  for (int v = 0; v < fine.rows; ++v)
    for (int u = 0; u < fine.cols; ++u)
      ASSERT_FLOAT_EQ(fine.at<float>(v, u), hole.contains({u, v}) ? 10.5f : 10.0f) << u << "," << v;
}

TEST(FillHoles, KeepsHolesWhereTheCoarseLevelHasNone) {
  cv::Mat fine(8, 8, CV_32FC1, cv::Scalar(kInvalidDisparity));
  cv::Mat coarse(4, 4, CV_32FC1, cv::Scalar(3.0f));
  coarse(cv::Rect(0, 0, 2, 4)).setTo(kInvalidDisparity);  // the left half of the coarse level
  fillHolesFromCoarser(fine, coarse, 1.0);
  EXPECT_EQ(cv::countNonZero(fine(cv::Rect(0, 0, 4, 8)) >= 0), 0);
  EXPECT_EQ(cv::countNonZero(fine(cv::Rect(4, 0, 4, 8)) == 6.0f), 32);
}

TEST(FillHoles, RejectsAForegroundValueInAnOcclusion) {
  // One row: background 10 px, an occlusion hole, then a foreground object at 20 px.
  cv::Mat fine(1, 8, CV_32FC1, cv::Scalar(10.0f));
  fine(cv::Rect(4, 0, 4, 1)).setTo(20.0f);
  fine(cv::Rect(2, 0, 2, 1)).setTo(kInvalidDisparity);
  cv::Mat fattened(1, 4, CV_32FC1, cv::Scalar(10.0f));  // 20 px at full resolution
  cv::Mat checked = fine.clone();
  fillHolesFromCoarser(checked, fattened, 1.0);
  EXPECT_LT(checked.at<float>(0, 2), 0.0f);
  EXPECT_LT(checked.at<float>(0, 3), 0.0f);
  fillHolesFromCoarser(fine, fattened, -1.0);  // the check disabled: every hole is filled
  EXPECT_FLOAT_EQ(fine.at<float>(0, 2), 20.0f);
  // The background value passes the check.
  cv::Mat again(1, 8, CV_32FC1, cv::Scalar(10.0f));
  again(cv::Rect(2, 0, 2, 1)).setTo(kInvalidDisparity);
  fillHolesFromCoarser(again, cv::Mat(1, 4, CV_32FC1, cv::Scalar(5.0f)), 1.0);
  EXPECT_FLOAT_EQ(again.at<float>(0, 3), 10.0f);
}

TEST(MrSgbm, FillsHolesButNotOcclusionsWithForeground) {
  // Background at 8 px, a square at 24 px: a 16 px wide occlusion left of the square.
  const cv::Rect square(140, 70, 80, 100);
  const Pair pair = renderOcclusion({320, 240}, 8.0, 24.0, square);
  MrSgbm sgbm(fullFrame(1)), mr_sgbm(fullFrame(4));
  const cv::Mat d1 = sgbm.compute(pair.left, pair.right);
  const cv::Mat d4 = mr_sgbm.compute(pair.left, pair.right);
  cv::Mat truth(d1.size(), CV_32F, cv::Scalar(8.0f));
  truth(square).setTo(24.0f);
  cv::Mat inside = cv::Mat::zeros(d1.size(), CV_8UC1);
  inside(cv::Rect(40, 8, 272, 224)).setTo(1);  // where the background's match is in the image
  const cv::Rect occlusion(square.x - 16, square.y, 16, square.height);
  inside(occlusion).setTo(0);
  const DisparityScores s1 = scoreDisparity(d1, truth, inside, 1.0);
  const DisparityScores s4 = scoreDisparity(d4, truth, inside, 1.0);
  EXPECT_GE(s4.density_pct, s1.density_pct);
  EXPECT_GT(s4.density_pct, 97.0);
  EXPECT_LT(s4.bad3_pct, 1.0);  // here: errors above 1 px
  // In the occlusion the coarse levels may add background values (8 px) only: the square's
  // 24 px appear there no more often than in MR-SGBM's own full-resolution level. Without the
  // check the coarse levels, which fatten the square, smear it into the occlusion.
  std::vector<cv::Mat> levels;
  mr_sgbm.compute(pair.left, pair.right, &levels);
  const cv::Mat level0 = levels[0];  // the whole image: the ROI is the full frame here
  StereoParams unchecked = fullFrame(4);
  unchecked.fill_max_excess = -1.0;
  const cv::Mat dn = MrSgbm(unchecked).compute(pair.left, pair.right);
  const int foreground_level0 = cv::countNonZero(level0(occlusion) > 10.0f);
  EXPECT_EQ(cv::countNonZero(d4(occlusion) > 10.0f), foreground_level0);
  EXPECT_GT(cv::countNonZero(dn(occlusion) > 10.0f), 10 * std::max(foreground_level0, 10));
  EXPECT_GT(cv::countNonZero(d4(occlusion) >= 0.0f), 2 * cv::countNonZero(level0(occlusion) >= 0.0f));
  EXPECT_GT(cv::countNonZero(d4(occlusion) >= 0.0f), 2 * cv::countNonZero(d1(occlusion) >= 0.0f));
}

TEST(MrSgbm, RejectsBadInputAndParameters) {
  MrSgbm matcher(fullFrame(4));
  const cv::Mat grey(120, 160, CV_8UC1, cv::Scalar(0));
  EXPECT_THROW(matcher.compute(grey, cv::Mat(120, 161, CV_8UC1)), StereoError);
  EXPECT_THROW(matcher.compute(cv::Mat(120, 160, CV_16UC1), grey), StereoError);
  EXPECT_THROW(matcher.compute(cv::Mat(), grey), StereoError);
  StereoParams p;
  p.block_size = 4;
  EXPECT_THROW(MrSgbm{p}, StereoError);
  p = StereoParams();
  p.roi_top_fraction = 0.8;
  p.roi_bottom_fraction = 0.5;
  EXPECT_THROW(MrSgbm{p}, StereoError);
  EXPECT_EQ(sgbmModeFromString("hh4"), SgbmMode::kHh4);
  EXPECT_THROW(sgbmModeFromString("SGBM"), StereoError);
}

TEST(MrSgbm, FineRangeAppliesToTheFullResolutionLevelOnly) {
  StereoParams p = fullFrame(4);
  p.num_disparities = 64;
  p.fine_disparities = 20;  // rounded up to 32
  MrSgbm mr(p);
  EXPECT_EQ(mr.levelDisparities(), (std::vector<int>{32, 32, 16, 16}));
  EXPECT_EQ(mr.maxDisparity(), 63);  // the range the pyramid covers
  p.fine_disparities = 0;
  EXPECT_EQ(MrSgbm(p).levelDisparities().front(), 64);
  p.fine_disparities = 200;  // never more than num_disparities
  EXPECT_EQ(MrSgbm(p).levelDisparities().front(), 64);
  p = fullFrame(1);
  p.num_disparities = 64;
  p.fine_disparities = 32;  // single-level SGBM searches the whole range
  EXPECT_EQ(MrSgbm(p).levelDisparities(), (std::vector<int>{64}));
  p.fine_disparities = -1;
  EXPECT_THROW(MrSgbm{p}, StereoError);
  // A plane within the fine range is recovered as with the full search.
  const Pair pair = renderPlane({320, 240}, 12.25, 0.0, 0.0, 3);
  p = fullFrame(4);
  p.num_disparities = 64;
  p.fine_disparities = 32;
  const PlaneErrors e = scorePlane(MrSgbm(p).compute(pair.left, pair.right), 12.25, 0.0, 0.0, 8);
  EXPECT_GT(e.density, 0.98);
  EXPECT_LT(e.median_abs, 0.25);
}

TEST(MrSgbm, RowsBelowTheFineBottomComeFromTheHalfResolutionLevel) {
  const Pair pair = renderPlane({320, 240}, 12.25, 0.0, 0.0, 3);
  StereoParams p = fullFrame(4);
  p.fine_bottom_fraction = 0.75;
  MrSgbm matcher(p);
  EXPECT_EQ(matcher.fineRows(240), 180);
  std::vector<cv::Mat> levels;
  const cv::Mat disp = matcher.compute(pair.left, pair.right, &levels);
  // Level 0 matched rows [0, 180) only ...
  EXPECT_EQ(cv::countNonZero(levels[0].rowRange(180, 240) >= 0), 0);
  EXPECT_GT(disparityDensity(levels[0].rowRange(8, 172).colRange(24, 312).clone()), 0.98);
  // ... and below, the output is twice the half-resolution disparity of the same place.
  const cv::Mat band = disp.rowRange(184, 232).colRange(24, 312);
  EXPECT_GT(disparityDensity(band.clone()), 0.98);
  cv::Mat up;
  cv::resize(levels[1], up, disp.size(), 0, 0, cv::INTER_NEAREST);
  const cv::Mat expected = 2.0f * up.rowRange(184, 232).colRange(24, 312);
  EXPECT_EQ(cv::countNonZero(cv::abs(band - expected) > 1e-4f), 0);
  const PlaneErrors e = scorePlane(disp, 12.25, 0.0, 0.0, 8);
  EXPECT_LT(e.median_abs, 0.25);
  // Single-level SGBM matches the whole region at full resolution.
  StereoParams single = p;
  single.levels = 1;
  EXPECT_EQ(MrSgbm(single).fineRows(240), 240);
  p.fine_bottom_fraction = 0.0;  // not below the region's top
  EXPECT_THROW(MrSgbm{p}, StereoError);
  single.fine_bottom_fraction = 0.0;  // unused without a pyramid
  EXPECT_NO_THROW(MrSgbm{single});
}

TEST(MrSgbm, OneThreadGivesTheDisparitiesOfOneStripe) {
  // threads = 1 matches level 0 in one piece on the calling thread; with 2 stripes a few
  // pixels differ (SGBM aggregates over the stripe's rows only), the rest agree.
  const Pair pair = renderPlane({320, 240}, 12.25, 0.0, 0.0, 3);
  StereoParams p = fullFrame(4);
  p.threads = 1;
  const cv::Mat serial = MrSgbm(p).compute(pair.left, pair.right);
  const PlaneErrors e = scorePlane(serial, 12.25, 0.0, 0.0, 8);
  EXPECT_GT(e.density, 0.98);
  EXPECT_LT(e.median_abs, 0.25);
  p.threads = 2;
  const cv::Mat striped = MrSgbm(p).compute(pair.left, pair.right);
  const cv::Mat diff = cv::abs(serial - striped);
  EXPECT_LT(cv::countNonZero(diff > 1e-4f), static_cast<int>(diff.total() / 200));
  p.threads = -1;
  EXPECT_THROW(MrSgbm{p}, StereoError);
}

TEST(MrSgbm, RegionOfInterestLeavesTheRowsAboveInvalid) {
  const Pair pair = renderPlane({320, 240}, 12.25, 0.0, 0.0, 3);
  StereoParams p = fullFrame(4);
  p.roi_top_fraction = 0.5;
  MrSgbm matcher(p);
  EXPECT_EQ(matcher.roiRows(240), cv::Range(120, 240));
  const cv::Mat disp = matcher.compute(pair.left, pair.right);
  EXPECT_EQ(cv::countNonZero(disp.rowRange(0, 120) >= 0), 0);
  EXPECT_GT(disparityDensity(disp.rowRange(128, 232).colRange(24, 312).clone()), 0.98);
}

TEST(PointCloud, AKnownDisparityReprojectsToAKnownPoint) {
  // fx 800, fy 810, cx 320, cy 240, B 0.12 m: the right camera's P[3] = -fx B = -96.
  const std::array<double, 12> p_left{800, 0, 320, 0, 0, 810, 240, 0, 0, 0, 1, 0};
  const std::array<double, 12> p_right{800, 0, 320, -96, 0, 810, 240, 0, 0, 0, 1, 0};
  const StereoModel model = StereoModel::fromProjections(p_left, p_right);
  EXPECT_DOUBLE_EQ(model.baseline, 0.12);
  cv::Mat disp(480, 640, CV_32FC1, cv::Scalar(kInvalidDisparity));
  disp.at<float>(300, 420) = 16.0f;   // Z = 800 * 0.12 / 16 = 6 m
  disp.at<float>(10, 10) = NAN;       // dropped
  disp.at<float>(20, 20) = 1.0f;      // Z = 96 m, beyond max_depth: dropped
  disp.at<float>(30, 30) = 200.0f;    // Z = 0.48 m, nearer than min_depth: dropped
  cv::Mat colour(480, 640, CV_8UC3, cv::Scalar(0, 0, 0));
  colour.at<cv::Vec3b>(300, 420) = cv::Vec3b(10, 20, 30);  // B, G, R
  const PointCloud cloud = reprojectToCloud(disp, colour, model);
  ASSERT_EQ(cloud.size(), 1u);
  EXPECT_NEAR(cloud.xyz[0].z, 6.0, 1e-5);
  EXPECT_NEAR(cloud.xyz[0].x, (420 - 320) * 6.0 / 800, 1e-5);
  EXPECT_NEAR(cloud.xyz[0].y, (300 - 240) * 6.0 / 810, 1e-5);
  EXPECT_EQ(cloud.rgb[0], cv::Vec3b(30, 20, 10));
  CloudLimits wide;
  wide.max_depth = 100.0;
  wide.min_depth = 0.1;
  EXPECT_EQ(reprojectToCloud(disp, cv::Mat(), model, wide).size(), 3u);
}

TEST(PointCloud, RejectsAMissingProjectionOrBaseline) {
  const std::array<double, 12> zero{};
  const std::array<double, 12> p{800, 0, 320, 0, 0, 810, 240, 0, 0, 0, 1, 0};
  EXPECT_THROW(StereoModel::fromProjections(zero, p), StereoError);
  EXPECT_THROW(StereoModel::fromProjections(p, p), StereoError);  // P[3] = 0: no baseline
  EXPECT_THROW(StereoModel::fromProjections(p, zero), StereoError);
}

TEST(DisparityScores, CountsDensityBadPixelsAndErrorOverTheGroundTruth) {
  // Ground truth on 8 of 10 pixels; the disparity misses 2 of them, is 4 px off on 1 and
  // 1 px off on another; a pixel without ground truth is never counted.
  cv::Mat gt = (cv::Mat_<float>(1, 10) << 10, 10, 10, 10, 10, 10, 10, 10, 0, NAN);
  cv::Mat d = (cv::Mat_<float>(1, 10) << 10, 10, 10, 10, 14, 11, -1, -1, 50, 50);
  const DisparityScores s = scoreDisparity(d, gt);
  EXPECT_EQ(s.ground_truth_pixels, 8u);
  EXPECT_DOUBLE_EQ(s.density_pct, 75.0);
  EXPECT_NEAR(s.bad3_pct, 100.0 / 6.0, 1e-9);
  EXPECT_NEAR(s.mae_px, 5.0 / 6.0, 1e-9);
  cv::Mat region = cv::Mat::zeros(1, 10, CV_8UC1);
  region.colRange(4, 8).setTo(1);  // the 14, 11 and the two holes
  const DisparityScores r = scoreDisparity(d, gt, region);
  EXPECT_DOUBLE_EQ(r.density_pct, 50.0);
  EXPECT_DOUBLE_EQ(r.bad3_pct, 50.0);
  EXPECT_DOUBLE_EQ(disparityDensity(d), 0.8);
}

TEST(GroundPlane, RansacFindsAKnownTiltedPlaneAmongOutliers) {
  // A road 1.5 m below the camera, pitched by 2 deg (its normal tilted in the y-z plane),
  // with 2 cm noise, plus a wall of points and scattered outliers.
  const double tilt = 2.0 * M_PI / 180.0;
  const Eigen::Vector3d up(0.0, -std::cos(tilt), std::sin(tilt));  // unit normal, pointing up
  cv::RNG rng(3);
  std::vector<cv::Point3f> pts;
  for (int i = 0; i < 4000; ++i) {
    const double x = rng.uniform(-4.0, 4.0), z = rng.uniform(5.0, 20.0);
    // Solve up . p + 1.5 = 0 for y, then add noise.
    const double y = (1.5 + up.x() * x + up.z() * z) / std::cos(tilt) + rng.gaussian(0.02);
    pts.emplace_back(x, y, z);
  }
  for (int i = 0; i < 1500; ++i) pts.emplace_back(3.0, rng.uniform(-2.0, 1.4), rng.uniform(5.0, 20.0));
  for (int i = 0; i < 1000; ++i)
    pts.emplace_back(rng.uniform(-5.0, 5.0), rng.uniform(0.0, 3.0), rng.uniform(5.0, 20.0));
  const GroundPlane g = fitGroundPlane(pts);
  EXPECT_NEAR(g.cameraHeight(), 1.5, 0.01);
  EXPECT_NEAR(g.tiltDeg(), 2.0, 0.1);
  EXPECT_NEAR(g.normal.dot(up), 1.0, 1e-4);
  EXPECT_GT(g.inliers, 3500u);
  EXPECT_EQ(fitGroundPlane({}).inliers, 0u);
}
