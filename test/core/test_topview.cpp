// Known-answer tests of the stereo top view: synthetic ground patterns given as point
// clouds in the left optical frame of a camera 1.7 m above base_link.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>

#include "satloc/topview/homography.h"
#include "satloc/topview/top_view.h"

namespace {

using satloc::stereo::PointCloud;
using satloc::topview::DropCounts;
using satloc::topview::FrameCells;
using satloc::topview::TopView;
using satloc::topview::TopViewAccumulator;
using satloc::topview::TopViewParams;

constexpr double kCameraHeight = 1.7;

/// base_link <- left optical (z forward, x right, y down), 1.7 m above the ground.
Eigen::Isometry3d baseTOptical() {
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d(0, -1, 0);  // optical x: right = -y
  R.col(1) = Eigen::Vector3d(0, 0, -1);  // optical y: down = -z
  R.col(2) = Eigen::Vector3d(1, 0, 0);   // optical z: forward = x
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = Eigen::Vector3d(0.0, 0.0, kCameraHeight);
  return T;
}

/// Planar pose (x, y, yaw) of base_link in odom.
Eigen::Isometry3d planar(double x, double y, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, 0.0);
  return T;
}

/// A ground grid of points (every `step` m over the world box), coloured by `colour(x, y)`
/// in world coordinates, as seen from base_link pose `odom_T_base`: a cloud in the optical frame.
PointCloud groundCloud(const Eigen::Isometry3d& odom_T_base, double x0, double x1, double y0, double y1,
                       double step, const std::function<cv::Vec3b(double, double)>& colour) {
  PointCloud cloud;
  const Eigen::Isometry3d optical_T_odom = (odom_T_base * baseTOptical()).inverse();
  for (double x = x0 + step / 2; x < x1; x += step) {
    for (double y = y0 + step / 2; y < y1; y += step) {
      const Eigen::Vector3d q = optical_T_odom * Eigen::Vector3d(x, y, 0.0);
      cloud.xyz.emplace_back(q.x(), q.y(), q.z());
      cloud.rgb.push_back(colour(x, y));
    }
  }
  return cloud;
}

/// The view's cell (row, column) that holds base_link (x, y).
cv::Point cellOf(const TopView& view, double x, double y) {
  const Eigen::Vector2d uv = view.grid.mapToPixel(Eigen::Vector2d(x, y));
  return cv::Point(static_cast<int>(std::lround(uv.x())), static_cast<int>(std::lround(uv.y())));
}

TopViewParams smallParams() {
  TopViewParams p;
  p.resolution = 0.25;
  p.forward_m = 20.0;
  p.behind_m = 4.0;
  p.lateral_m = 10.0;
  p.max_range_m = 30.0;
  p.max_width_m = 10.0;
  return p;
}

TEST(TopView, GridPlacesBaseLinkOnACellCorner) {
  const auto grid = satloc::topview::topViewGrid(smallParams());
  EXPECT_EQ(grid.width, 96);   // (20 + 4) / 0.25
  EXPECT_EQ(grid.height, 40);  // 10 / 0.25
  EXPECT_DOUBLE_EQ(grid.origin.x(), -4.0);
  EXPECT_DOUBLE_EQ(grid.origin.y(), -5.0);
}

TEST(TopView, GroundPatternFillsKnownCellsAndDropsPointsAboveTheCamera) {
  const TopViewParams p = smallParams();
  // A checkerboard of 1 m squares over x 2..12 m, y -3..3 m (base_link = odom here).
  auto checker = [](double x, double y) {
    const bool white = (static_cast<int>(std::floor(x)) + static_cast<int>(std::floor(y))) % 2 == 0;
    return white ? cv::Vec3b(200, 200, 200) : cv::Vec3b(40, 40, 40);
  };
  PointCloud cloud = groundCloud(Eigen::Isometry3d::Identity(), 2, 12, -3, 3, 0.05, checker);
  // A red object over x 5..6 m, y 0..1 m, 2.5 m up (above the camera): must vanish.
  const Eigen::Isometry3d optical_T_base = baseTOptical().inverse();
  for (int i = 0; i < 20; ++i) {
    for (int j = 0; j < 20; ++j) {
      const Eigen::Vector3d q = optical_T_base * Eigen::Vector3d(5.025 + 0.05 * i, 0.025 + 0.05 * j, 2.5);
      cloud.xyz.emplace_back(q.x(), q.y(), q.z());
      cloud.rgb.emplace_back(255, 0, 0);
    }
  }
  cloud.xyz.emplace_back(std::numeric_limits<float>::quiet_NaN(), 0.f, 1.f);
  cloud.rgb.emplace_back(0, 255, 0);
  DropCounts counts;
  FrameCells cells = satloc::topview::frameCells(cloud, baseTOptical(), p, &counts);
  EXPECT_EQ(counts.above_camera, 400u);
  EXPECT_EQ(counts.invalid, 1u);
  EXPECT_EQ(counts.kept, 200u * 120u);
  EXPECT_EQ(cells.xyz.size(), 40u * 24u);  // 10 m x 6 m of 0.25 m cells

  TopViewAccumulator acc(p);
  acc.add(std::move(cells), Eigen::Isometry3d::Identity());
  const TopView view = acc.view();
  EXPECT_EQ(cv::countNonZero(view.known), 40 * 24);
  for (double x = 2.125; x < 12.0; x += 0.25) {
    for (double y = -2.875; y < 3.0; y += 0.25) {
      const cv::Point c = cellOf(view, x, y);
      ASSERT_NE(view.known.at<uint8_t>(c), 0) << x << " " << y;
      const cv::Vec3b expected = checker(x, y);
      EXPECT_EQ(view.bgr.at<cv::Vec3b>(c), expected) << x << " " << y;  // no red bled in
    }
  }
  EXPECT_EQ(view.known.at<uint8_t>(cellOf(view, 1.0, 0.0)), 0);   // before the pattern
  EXPECT_EQ(view.known.at<uint8_t>(cellOf(view, 13.0, 0.0)), 0);  // beyond it
  EXPECT_EQ(view.known.at<uint8_t>(cellOf(view, 6.0, 4.0)), 0);   // beside it
  // Coverage ahead: the pattern's 10 m x 6 m of a 20 m x 10 m box.
  EXPECT_NEAR(view.coverageAhead(20.0, 5.0), 0.3, 0.02);
}

TEST(TopView, RangeAndWidthLimitsDropPoints) {
  TopViewParams p = smallParams();
  p.max_range_m = 8.0;
  p.max_width_m = 1.0;
  const PointCloud cloud = groundCloud(Eigen::Isometry3d::Identity(), 2, 12, -3, 3, 0.25,
                                       [](double, double) { return cv::Vec3b(90, 90, 90); });
  const FrameCells cells = satloc::topview::frameCells(cloud, baseTOptical(), p);
  for (const auto& xyz : cells.xyz) {
    EXPECT_LE(std::hypot(xyz.x(), xyz.y()), 8.0);
    EXPECT_LE(std::abs(xyz.y()), 1.0);
  }
  EXPECT_EQ(cells.xyz.size(), 8u * 24u);  // y in -1..1 (8 cells), x 2..~7.9 (24 cells)
}

TEST(TopView, TwoFramesShiftedByAKnownMotionAccumulateInAlignment) {
  const TopViewParams p = smallParams();
  // World: grey ground with a white bar 0.5 m long across the road at world x 10.0..10.5.
  auto bar = [](double x, double) {
    return x >= 10.0 && x < 10.5 ? cv::Vec3b(250, 250, 250) : cv::Vec3b(60, 60, 60);
  };
  const Eigen::Isometry3d pose_a = Eigen::Isometry3d::Identity();
  const Eigen::Isometry3d pose_b = planar(2.0, 0.5, 0.0);  // 2 m ahead, 0.5 m left
  TopViewAccumulator acc(p);
  acc.add(satloc::topview::frameCells(groundCloud(pose_a, 2, 14, -3, 3, 0.05, bar), baseTOptical(), p), pose_a);
  acc.add(satloc::topview::frameCells(groundCloud(pose_b, 2, 16, -3, 3, 0.05, bar), baseTOptical(), p), pose_b);
  const TopView view = acc.view();
  // In pose b's base_link the bar lies at x 8.0..8.5: both frames put it there, pure white.
  for (double y = -2.375; y <= 2.4; y += 0.25) {
    EXPECT_EQ(view.bgr.at<cv::Vec3b>(cellOf(view, 8.125, y)), cv::Vec3b(250, 250, 250)) << y;
    EXPECT_EQ(view.bgr.at<cv::Vec3b>(cellOf(view, 8.375, y)), cv::Vec3b(250, 250, 250)) << y;
    EXPECT_EQ(view.bgr.at<cv::Vec3b>(cellOf(view, 7.875, y)), cv::Vec3b(60, 60, 60)) << y;
    EXPECT_EQ(view.bgr.at<cv::Vec3b>(cellOf(view, 10.125, y)), cv::Vec3b(60, 60, 60)) << y;
  }
  // Frame a saw world x 2..14 = x 0..12 in b's base_link: the cells behind b's own view
  // (x 0..2) are known only through the accumulation; world y -3..3 is y -3.5..2.5 here.
  EXPECT_NE(view.known.at<uint8_t>(cellOf(view, 0.125, -3.375)), 0);
  EXPECT_EQ(view.known.at<uint8_t>(cellOf(view, 0.125, 2.625)), 0);
  EXPECT_EQ(view.known.at<uint8_t>(cellOf(view, -0.125, 0.0)), 0);
}

TEST(TopView, NewerFramesWeighMoreAndOldFramesAreForgotten) {
  TopViewParams p = smallParams();
  p.frames = 2;
  p.decay = 0.5;
  auto uniform = [](uint8_t v) { return [v](double, double) { return cv::Vec3b(v, v, v); }; };
  const auto motion = planar(0.0, 0.0, 0.0);
  TopViewAccumulator acc(p);
  acc.add(satloc::topview::frameCells(groundCloud(motion, 2, 6, -1, 1, 0.05, uniform(30)), baseTOptical(), p),
          motion);
  acc.add(satloc::topview::frameCells(groundCloud(motion, 2, 6, -1, 1, 0.05, uniform(90)), baseTOptical(), p),
          motion);
  // Weights 1 (newest) and 0.5: (90 + 0.5 * 30) / 1.5 = 70.
  EXPECT_EQ(acc.view().bgr.at<cv::Vec3b>(cellOf(acc.view(), 3.125, 0.125)), cv::Vec3b(70, 70, 70));
  acc.add(satloc::topview::frameCells(groundCloud(motion, 2, 6, -1, 1, 0.05, uniform(150)), baseTOptical(), p),
          motion);
  // K = 2: the 30 frame is gone: (150 + 0.5 * 90) / 1.5 = 130.
  EXPECT_EQ(acc.size(), 2u);
  EXPECT_EQ(acc.view().bgr.at<cv::Vec3b>(cellOf(acc.view(), 3.125, 0.125)), cv::Vec3b(130, 130, 130));
}

TEST(TopView, LowestZKeepsTheRoadUnderAnObstacleLowerThanTheCamera) {
  TopViewParams p = smallParams();
  p.lowest_z = true;
  PointCloud cloud = groundCloud(Eigen::Isometry3d::Identity(), 4, 5, 0, 1, 0.05,
                                 [](double, double) { return cv::Vec3b(80, 80, 80); });
  const Eigen::Isometry3d optical_T_base = baseTOptical().inverse();
  for (double x = 4.025; x < 5.0; x += 0.05) {  // a car roof at 1.2 m over the same cells
    const Eigen::Vector3d q = optical_T_base * Eigen::Vector3d(x, 0.5, 1.2);
    cloud.xyz.emplace_back(q.x(), q.y(), q.z());
    cloud.rgb.emplace_back(0, 0, 255);
  }
  TopViewAccumulator acc(p);
  acc.add(satloc::topview::frameCells(cloud, baseTOptical(), p), Eigen::Isometry3d::Identity());
  const TopView view = acc.view();
  EXPECT_EQ(view.bgr.at<cv::Vec3b>(cellOf(view, 4.375, 0.625)), cv::Vec3b(80, 80, 80));
}

TEST(TopView, FeaturesOfAMarkingLineAreFound) {
  const TopViewParams p = smallParams();
  // Dark asphalt with a 0.25 m wide white line along x (y 1.0..1.25) from x 4 to 14 m.
  auto line = [](double x, double y) {
    return x >= 4.0 && x < 14.0 && y >= 1.0 && y < 1.25 ? cv::Vec3b(230, 230, 230) : cv::Vec3b(70, 70, 70);
  };
  TopViewAccumulator acc(p);
  acc.add(satloc::topview::frameCells(groundCloud(Eigen::Isometry3d::Identity(), 2, 16, -3, 3, 0.05, line),
                                      baseTOptical(), p),
          Eigen::Isometry3d::Identity());
  TopView view = acc.view();
  satloc::topview::computeFeatures(&view, satloc::maps::FeatureParams());
  ASSERT_EQ(view.features.size(), view.known.size());
  EXPECT_EQ(cv::countNonZero(view.features), 40);  // the line's 10 m of 0.25 m cells, nothing else
  for (double x = 4.125; x < 14.0; x += 0.25) {
    EXPECT_NE(view.features.at<uint8_t>(cellOf(view, x, 1.125)), 0) << x;
  }
  EXPECT_EQ(view.features.at<uint8_t>(cellOf(view, 8.0, 0.875)), 0);
}

TEST(TopView, EmptyCloudGivesAnUnknownView) {
  const TopViewParams p = smallParams();
  TopViewAccumulator acc(p);
  EXPECT_EQ(cv::countNonZero(acc.view().known), 0);
  acc.add(satloc::topview::frameCells(PointCloud(), baseTOptical(), p), Eigen::Isometry3d::Identity());
  TopView view = acc.view();
  satloc::topview::computeFeatures(&view, satloc::maps::FeatureParams());
  EXPECT_EQ(cv::countNonZero(view.known), 0);
  EXPECT_EQ(cv::countNonZero(view.features), 0);
}

TEST(TopView, BadParametersAreNamed) {
  TopViewParams p = smallParams();
  p.frames = 0;
  try {
    TopViewAccumulator acc(p);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("frames"), std::string::npos);
  }
}

TEST(HomographyTopView, MapsCellsToTheirGroundPixels) {
  const TopViewParams p = smallParams();
  satloc::stereo::StereoModel cam;
  cam.fx = cam.fy = 400.0;
  cam.cx = 255.5;
  cam.cy = 191.5;
  cam.baseline = 0.12;
  const auto grid = satloc::topview::topViewGrid(p);
  const cv::Mat H = satloc::topview::groundHomography(grid, cam, baseTOptical());
  // Cell centre at base_link (10.125, 1.125, 0): 10.125 m ahead, 1.125 m left, 1.7 m below.
  const Eigen::Vector2d xy(10.125, 1.125);
  const Eigen::Vector2d uv = grid.mapToPixel(xy);
  cv::Mat q = H * (cv::Mat_<double>(3, 1) << uv.x(), uv.y(), 1.0);
  const double u = q.at<double>(0) / q.at<double>(2), v = q.at<double>(1) / q.at<double>(2);
  EXPECT_NEAR(u, 255.5 + 400.0 * (-1.125) / 10.125, 1e-9);
  EXPECT_NEAR(v, 191.5 + 400.0 * 1.7 / 10.125, 1e-9);

  // A camera image of flat ground: the lower half white, the upper half (sky) black.
  cv::Mat image(384, 512, CV_8UC3, cv::Scalar(0, 0, 0));
  image.rowRange(192, 384).setTo(cv::Scalar(255, 255, 255));
  const TopView view = satloc::topview::homographyTopView(image, cam, baseTOptical(), p);
  // The bottom row sees the ground at 1.7 * 400 / 192.5 = 3.53 m: nearer cells are unknown,
  // as are those behind the camera.
  EXPECT_EQ(view.known.at<uint8_t>(cellOf(view, 3.0, 0.0)), 0);
  EXPECT_EQ(view.known.at<uint8_t>(cellOf(view, -2.0, 0.0)), 0);
  ASSERT_NE(view.known.at<uint8_t>(cellOf(view, 6.0, 0.0)), 0);
  EXPECT_EQ(view.bgr.at<cv::Vec3b>(cellOf(view, 6.0, 0.0)), cv::Vec3b(255, 255, 255));
}

}  // namespace

TEST(TopView, LargeCloudsSummedInStripesGiveTheExactCellMeans) {
  // 100 points in each of 40 x 20 cells (a lattice of 2.5 cm over x 2..12 m, y -2.5..2.5 m):
  // 80 000 points, summed in two stripes (20 000 points or more make a stripe) (each thread its own sums, merged in order). Each
  // cell's centroid is its centre and its colour is the mean of its points' two colours.
  const int threads = cv::getNumThreads();
  cv::setNumThreads(2);
  const TopViewParams p = smallParams();
  auto colour = [](double x, double y) {
    const int cell = static_cast<int>(std::floor(x * 4)) * 7 + static_cast<int>(std::floor(y * 4 + 40));
    const bool odd = static_cast<int>(std::floor(x * 40)) % 2 == 1;  // alternate lattice columns
    return cv::Vec3b(cell % 200, 50 + (odd ? 20 : 0), 100);
  };
  const PointCloud cloud = groundCloud(Eigen::Isometry3d::Identity(), 2, 12, -2.5, 2.5, 0.025, colour);
  ASSERT_EQ(cloud.size(), 80000u);
  DropCounts counts;
  const FrameCells cells = satloc::topview::frameCells(cloud, baseTOptical(), p, &counts);
  cv::setNumThreads(threads);
  EXPECT_EQ(counts.kept, 80000u);
  ASSERT_EQ(cells.xyz.size(), 800u);
  for (size_t i = 0; i < cells.xyz.size(); ++i) {
    const Eigen::Vector3f& c = cells.xyz[i];
    const double cx = (std::floor(c.x() * 4) + 0.5) / 4, cy = (std::floor(c.y() * 4) + 0.5) / 4;
    EXPECT_NEAR(c.x(), cx, 1e-4);
    EXPECT_NEAR(c.y(), cy, 1e-4);
    EXPECT_NEAR(c.z(), 0.0, 1e-4);
    const cv::Vec3b rgb = colour(cx, cy);
    EXPECT_NEAR(cells.bgr[i][2], rgb[0], 1e-3);  // stored B, G, R
    EXPECT_NEAR(cells.bgr[i][1], 60.0, 1e-3);    // half the columns 50, half 70
    EXPECT_NEAR(cells.bgr[i][0], 100.0, 1e-3);
  }
}
