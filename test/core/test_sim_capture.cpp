// Known-answer tests of the other capture's road changes (Road::paint_changes,
// Road::resurfaced) and of the motion blur (satloc::sim::motion_blur).
#include <gtest/gtest.h>

#include <cmath>

#include "satloc/sim/ground.h"
#include "satloc/sim/motion_blur.h"

using namespace satloc::sim;

namespace {

/// A straight two-lane road along +x from x = 0 to 100 (s = x), a dashed centre line
/// (dashes at s mod 12 in [0, 3)) and edge lines, fresh paint.
Road marked_road() {
  Road r;
  r.points = {{0, 0}, {100, 0}};
  r.width = 7.0;
  r.edge_lines = true;
  r.paint_wear = -1.f;
  r.seed = 3;
  return r;
}

bool painted(const RoadNetwork& net, double x, double y) {
  return ground_albedo(net, x, y, 0.005, 1).albedo.x() > 0.4f;
}

}  // namespace

TEST(SimCaptureChanges, RemovedStretchHasNoPaintAndShiftedDashesMove) {
  Road r = marked_road();
  r.paint_changes = {{20.0, 40.0, 0.0, true}, {60.0, 80.0, 6.0, false}};
  const RoadNetwork changed({r}), drive({marked_road()});
  for (double s : {1.0, 25.0, 61.0, 73.0}) EXPECT_TRUE(painted(drive, s, 0.0)) << s;      // dashes
  EXPECT_TRUE(painted(drive, 30.0, 3.2));                                                  // edge line
  EXPECT_FALSE(painted(changed, 25.0, 0.0));                                               // removed
  EXPECT_FALSE(painted(changed, 30.0, 3.2));
  EXPECT_TRUE(painted(changed, 41.0, 3.2));                                                // after it
  // Shifted by 6 m: a dash where s + 6 mod 12 in [0, 3), i.e. s mod 12 in [6, 9).
  EXPECT_FALSE(painted(changed, 61.0, 0.0));
  EXPECT_FALSE(painted(changed, 73.0, 0.0));
  EXPECT_TRUE(painted(changed, 67.0, 0.0));
  EXPECT_FALSE(painted(drive, 67.0, 0.0));
  EXPECT_TRUE(painted(changed, 85.0, 0.0));  // past the stretch: the road's own dashes
  EXPECT_TRUE(painted(changed, 61.0, 3.2));  // edge lines are not dashed
}

TEST(SimCaptureChanges, ResurfacedPatchScalesTheAsphaltTone) {
  Road r = marked_road();
  r.edge_lines = false;
  r.centre_line = false;
  r.resurfaced = {{30.0, 50.0, -3.5, 0.0, 0.6f}};
  Road plain = r;
  plain.resurfaced.clear();
  const RoadNetwork changed({r}), drive({plain});
  for (double x : {31.0, 40.0, 49.0}) {
    const float a = ground_albedo(drive, x, -1.5, 0.01, 1).albedo.x();
    EXPECT_NEAR(ground_albedo(changed, x, -1.5, 0.01, 1).albedo.x(), 0.6f * a, 1e-6f * a) << x;
    EXPECT_EQ(ground_albedo(changed, x, 1.5, 0.01, 1).albedo.x(), ground_albedo(drive, x, 1.5, 0.01, 1).albedo.x());
  }
  EXPECT_EQ(ground_albedo(changed, 55.0, -1.5, 0.01, 1).albedo.x(),
            ground_albedo(drive, 55.0, -1.5, 0.01, 1).albedo.x());
}

namespace {

constexpr int kW = 160, kH = 120;

CameraModel camera() {
  CameraModel c;
  c.width = kW;
  c.height = kH;
  c.fx = c.fy = 200.0;
  c.cx = 79.5;
  c.cy = 59.5;
  return c;
}

/// Grey 40 left of column 80, 220 from it on.
cv::Mat edge() {
  cv::Mat m(kH, kW, CV_8UC1, cv::Scalar(40));
  m.colRange(80, kW).setTo(220);
  return m;
}

/// Columns of a row strictly between the two greys.
int ramp_width(const cv::Mat& m, int row) {
  int n = 0;
  for (int c = 0; c < kW; ++c) n += m.at<uint8_t>(row, c) > 41 && m.at<uint8_t>(row, c) < 219;
  return n;
}

}  // namespace

TEST(SimMotionBlur, SidewaysMotionOverAPlaneGivesARampOfFVTOverZ) {
  // Z = 4 m, v T = 0.12 m: 200 * 0.12 / 4 = 6 px. The ramp (a box of 6 px over the step,
  // sampled bilinearly) has 6 or 7 intermediate columns and its middle value at the edge.
  const cv::Mat depth(kH, kW, CV_32F, cv::Scalar(4.0f));
  ExposureMotion m;
  m.translation = Eigen::Vector3d(0.12, 0.0, 0.0);
  const cv::Mat out = motion_blur(edge(), depth, camera(), m);
  for (int row : {0, 60, 119}) {
    EXPECT_GE(ramp_width(out, row), 6);
    EXPECT_LE(ramp_width(out, row), 7);
    EXPECT_NEAR(0.5 * (out.at<uint8_t>(row, 79) + out.at<uint8_t>(row, 80)), 130.0, 6.0);
    // Slope 180 / 6 = 30 grey levels a column in the middle of the ramp.
    EXPECT_NEAR(out.at<uint8_t>(row, 81) - out.at<uint8_t>(row, 78), 3 * 30.0, 9.0);
  }
  const cv::Mat far(kH, kW, CV_32F, cv::Scalar(8.0f));  // twice as far: 3 px
  const cv::Mat out_far = motion_blur(edge(), far, camera(), m);
  EXPECT_GE(ramp_width(out_far, 60), 3);
  EXPECT_LE(ramp_width(out_far, 60), 4);
}

TEST(SimMotionBlur, RotationMovesTheSkyAndTranslationDoesNot) {
  const cv::Mat sky(kH, kW, CV_32F, cv::Scalar(0.0f));
  ExposureMotion turn;
  turn.rotation = Eigen::Vector3d(0.0, 0.02, 0.0);  // 2 * 200 * tan(0.01) = 4.0 px at the centre
  const cv::Mat out = motion_blur(edge(), sky, camera(), turn);
  EXPECT_GE(ramp_width(out, 60), 4);
  EXPECT_LE(ramp_width(out, 60), 5);
  ExposureMotion slide;
  slide.translation = Eigen::Vector3d(1.0, 0.0, 0.0);
  EXPECT_EQ(cv::norm(motion_blur(edge(), sky, camera(), slide), edge(), cv::NORM_INF), 0.0);
}

TEST(SimMotionBlur, NoMotionOrUnderAQuarterPixelCopiesTheImage) {
  cv::Mat img(kH, kW, CV_8UC3);
  cv::randu(img, 0, 256);
  const cv::Mat depth(kH, kW, CV_32F, cv::Scalar(2.0f));
  EXPECT_EQ(cv::norm(motion_blur(img, depth, camera(), ExposureMotion()), img, cv::NORM_INF), 0.0);
  ExposureMotion m;
  m.translation = Eigen::Vector3d(0.24 * 2.0 / 200.0, 0.0, 0.0);  // 0.24 px
  EXPECT_EQ(cv::norm(motion_blur(img, depth, camera(), m), img, cv::NORM_INF), 0.0);
  m.translation *= 2.0;
  EXPECT_GT(cv::norm(motion_blur(img, depth, camera(), m), img, cv::NORM_INF), 0.0);
}

TEST(SimMotionBlur, RejectsImagesItCannotBlur) {
  const cv::Mat depth(kH, kW, CV_32F, cv::Scalar(2.0f));
  EXPECT_THROW(motion_blur(cv::Mat(kH, kW, CV_32F), depth, camera(), ExposureMotion()), std::invalid_argument);
  EXPECT_THROW(motion_blur(edge(), cv::Mat(kH, kW, CV_64F), camera(), ExposureMotion()), std::invalid_argument);
  EXPECT_THROW(motion_blur(edge(), cv::Mat(kH / 2, kW, CV_32F), camera(), ExposureMotion()), std::invalid_argument);
}
