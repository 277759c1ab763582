// MR-SGBM on the real public pairs of ../shared/data: Middlebury Aloe (with ground truth)
// and KITTI 06 frame 12 (plausibility of the road plane against the KITTI camera height).
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "satloc/stereo/disparity_scores.h"
#include "satloc/stereo/ground_plane.h"
#include "satloc/stereo/mr_sgbm.h"
#include "satloc/stereo/point_cloud.h"

using namespace satloc::stereo;
namespace fs = std::filesystem;

namespace {

const fs::path kShared = SATLOC_SHARED_DATA;

// Skips the calling test with a clear message if a real-data file is missing.
#define REQUIRE_FILE(path)                                                            \
  if (!fs::exists(path)) GTEST_SKIP() << "real test data missing: " << (path).string()

}  // namespace

TEST(StereoReal, MiddleburyAloeMrSgbmIsDenserThanSgbmAtSimilarError) {
  const fs::path dir = kShared / "middlebury_aloe";
  REQUIRE_FILE(dir / "aloeL.jpg");
  REQUIRE_FILE(dir / "aloeR.jpg");
  REQUIRE_FILE(dir / "aloeGT.png");
  const cv::Mat left = cv::imread((dir / "aloeL.jpg").string());
  const cv::Mat right = cv::imread((dir / "aloeR.jpg").string());
  const cv::Mat gt = cv::imread((dir / "aloeGT.png").string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(left.empty() || right.empty() || gt.empty());
  StereoParams p;
  p.num_disparities = 224;  // the full-size pair's ground truth reaches 211 px
  p.fine_disparities = 0;  // not a road scene: the full-resolution level searches it all
  p.fine_bottom_fraction = 1.0;  // ... and matches every row
  p.roi_top_fraction = 0.0;
  p.levels = 1;
  MrSgbm sgbm(p);
  p.levels = 4;
  MrSgbm mr_sgbm(p);
  const DisparityScores s = scoreDisparity(sgbm.compute(left, right), gt);
  const DisparityScores m = scoreDisparity(mr_sgbm.compute(left, right), gt);
  RecordProperty("sgbm_density_pct", std::to_string(s.density_pct));
  RecordProperty("mr_sgbm_density_pct", std::to_string(m.density_pct));
  std::cout << "Aloe SGBM density " << s.density_pct << " % bad3 " << s.bad3_pct
            << " %; MR-SGBM density " << m.density_pct << " % bad3 " << m.bad3_pct << " %\n";
  EXPECT_GT(s.density_pct, 75.0);   // SGBM itself works on this pair ...
  EXPECT_LT(s.bad3_pct, 5.0);
  EXPECT_GT(m.density_pct, s.density_pct + 2.0);  // ... and MR-SGBM fills some of its holes
  EXPECT_LT(m.bad3_pct, s.bad3_pct + 2.0);        // without many more errors
}

TEST(StereoReal, KittiRoadPlaneLiesAtTheCameraHeight) {
  const fs::path dir = kShared / "kitti06_stereo";
  REQUIRE_FILE(dir / "kitti06-12.png");
  REQUIRE_FILE(dir / "kitti06-12-R.png");
  REQUIRE_FILE(dir / "KITTI04-12.yaml");
  const cv::Mat left = cv::imread((dir / "kitti06-12.png").string(), cv::IMREAD_GRAYSCALE);
  const cv::Mat right = cv::imread((dir / "kitti06-12-R.png").string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(left.empty() || right.empty());
  const YAML::Node calib = YAML::LoadFile((dir / "KITTI04-12.yaml").string());
  const double fx = calib["Camera.fx"].as<double>();
  const double bf = calib["Camera.bf"].as<double>();
  // The rectified pair's projection matrices as a CameraInfo would carry them.
  const std::array<double, 12> p_left{fx, 0, calib["Camera.cx"].as<double>(), 0,
                                      0, calib["Camera.fy"].as<double>(), calib["Camera.cy"].as<double>(), 0,
                                      0, 0, 1, 0};
  std::array<double, 12> p_right = p_left;
  p_right[3] = -bf;
  const StereoModel model = StereoModel::fromProjections(p_left, p_right);
  EXPECT_NEAR(model.baseline, 0.537, 0.001);
  StereoParams p;
  p.num_disparities = 128;  // the road 5 m ahead is at 76 px with KITTI's 0.54 m baseline
  p.fine_disparities = 0;  // the road itself needs the whole range at KITTI's baseline
  p.fine_bottom_fraction = 1.0;  // and its known answers are for full-resolution rows
  MrSgbm matcher(p);
  const cv::Mat disp = matcher.compute(left, right);
  const PointCloud cloud = reprojectToCloud(disp, left, model);
  const GroundPlane ground = fitGroundPlane(cloud.xyz);  // 5-20 m ahead, seeded RANSAC
  std::cout << "KITTI ground " << ground.cameraHeight() << " m below the camera, tilt "
            << ground.tiltDeg() << " deg, " << ground.inliers << " inliers of " << cloud.size()
            << " points\n";
  EXPECT_GT(ground.inliers, 5000u);
  EXPECT_NEAR(ground.cameraHeight(), 1.65, 0.10);  // the KITTI camera height
  EXPECT_LT(ground.tiltDeg(), 3.0);
}
