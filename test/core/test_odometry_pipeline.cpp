// The full visual odometry pipeline on rendered textured scenes with known motion.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "satloc/odometry/stereo_odometry.h"
#include "test_odometry_render.h"

namespace odo = satloc::odometry;
using satloc_test::bumblebee2;
using satloc_test::corridor_scene;
using satloc_test::increment;
using satloc_test::render_pair;

namespace {

const cv::Size kSize(1024, 768);

const satloc_test::Scene& the_scene() {
  static const satloc_test::Scene scene = corridor_scene();
  return scene;
}

double yaw_deg(const Eigen::Isometry3d& T) {
  // Heading change about the camera's -y axis (left positive) of the forward axis.
  const Eigen::Vector3d z = T.linear() * Eigen::Vector3d::UnitZ();
  return std::atan2(-z.x(), z.z()) * 180.0 / M_PI;
}

struct Drive {
  std::vector<Eigen::Isometry3d> poses;  // true left-camera poses
  std::vector<std::pair<cv::Mat, cv::Mat>> pairs;
};

Drive make_drive(int frames, double forward, double yaw_per_frame_deg) {
  const satloc_test::Scene& scene = the_scene();
  Drive d;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  for (int k = 0; k < frames; ++k) {
    if (k > 0) pose = pose * increment(forward, 0.0, yaw_per_frame_deg);
    d.poses.push_back(pose);
    d.pairs.push_back(render_pair(scene, bumblebee2(), kSize, pose));
  }
  return d;
}

}  // namespace

TEST(OdometryPipeline, FeaturesAreBucketed) {
  const auto pair = render_pair(the_scene(), bumblebee2(), kSize, Eigen::Isometry3d::Identity());
  odo::FeatureParams p;
  const odo::FeatureSet set = odo::detect_features(pair.first, p);
  ASSERT_GT(set.size(), 1000u);
  const int cols = (kSize.width + p.bucket_size_px - 1) / p.bucket_size_px;
  std::vector<int> count(static_cast<std::size_t>(cols * ((kSize.height + p.bucket_size_px - 1) / p.bucket_size_px)), 0);
  for (const auto& f : set.features()) {
    EXPECT_GE(f.u, p.border_px);
    EXPECT_GE(f.v, p.border_px);
    ++count[static_cast<std::size_t>(static_cast<int>(f.v) / p.bucket_size_px * cols + static_cast<int>(f.u) / p.bucket_size_px)];
  }
  EXPECT_LE(*std::max_element(count.begin(), count.end()), p.bucket_max_features);
  // The ground fills the lower half: nearly every bucket there holds features.
  int lower = 0, lower_filled = 0;
  for (std::size_t b = 0; b < count.size(); ++b) {
    const int row = static_cast<int>(b) / cols;
    const int col = static_cast<int>(b) % cols;
    if (row * p.bucket_size_px > 420 && row * p.bucket_size_px < 730 && col > 0 && col < cols - 1) {
      ++lower;
      lower_filled += count[b] > 0 ? 1 : 0;
    }
  }
  EXPECT_GT(lower_filled, 0.9 * lower);
  EXPECT_THROW(odo::detect_features(cv::Mat(100, 100, CV_32F), p), std::invalid_argument);
}

// The descriptor is the 3x3 Sobel gradients (u, then v) on a 4x4 lattice (offsets -5, -2, 2,
// 5 px) around the feature, as cv::Sobel and convertTo(CV_8U, 0.25, 128) make them, on a
// rendered frame and on noise (whose gradients saturate and hit every rounding tie).
TEST(OdometryPipeline, DescriptorsSampleOpenCVsScaledSobelGradients) {
  cv::Mat noise(240, 320, CV_8UC1);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  const auto pair = render_pair(the_scene(), bumblebee2(), kSize, Eigen::Isometry3d::Identity());
  for (const cv::Mat& grey : {pair.first, noise}) {
    odo::FeatureParams p;
    p.border_px = 0;  // the least border (7 px): the outermost samples' neighbourhoods touch the edge
    const odo::FeatureSet set = odo::detect_features(grey, p);
    ASSERT_GT(set.size(), 100u);
    cv::Mat gu, gv;
    cv::Sobel(grey, gu, CV_16S, 1, 0, 3);
    cv::Sobel(grey, gv, CV_16S, 0, 1, 3);
    gu.convertTo(gu, CV_8U, 0.25, 128.0);
    gv.convertTo(gv, CV_8U, 0.25, 128.0);
    const int lattice[4] = {-5, -2, 2, 5};
    int mismatches = 0;
    for (const odo::Feature& f : set.features()) {
      int k = 0;
      for (int oy : lattice) {
        for (int ox : lattice) {
          const int u = static_cast<int>(f.u) + ox, v = static_cast<int>(f.v) + oy;
          mismatches += f.descriptor[k] != gu.at<uint8_t>(v, u);
          mismatches += f.descriptor[k + 16] != gv.at<uint8_t>(v, u);
          ++k;
        }
      }
    }
    EXPECT_EQ(mismatches, 0);
  }
}

TEST(OdometryPipeline, CircularMatchesAgreeWithTheTrueMotion) {
  const Drive d = make_drive(2, 1.0, 1.5);
  odo::MatchParams mp;
  odo::FeatureParams fp;
  const odo::StereoCamera cam = bumblebee2();
  const auto frame = [&](int k) {
    return odo::StereoFrame{d.pairs[k].first, d.pairs[k].second, odo::detect_features(d.pairs[k].first, fp),
                            odo::detect_features(d.pairs[k].second, fp)};
  };
  const odo::StereoFrame f0 = frame(0), f1 = frame(1);
  for (const bool predicted : {false, true}) {
    const Eigen::Isometry3d truth = d.poses[0].inverse() * d.poses[1];
    const odo::CircularMatches cm = odo::circular_match(f0, f1, cam, mp, predicted ? &truth : nullptr);
    ASSERT_GT(cm.matches.size(), 200u) << "predicted=" << predicted;
    // Each match against the truth: the scene point behind its left(t-1) pixel, projected
    // into the other three images by the renderer's geometry.
    std::vector<double> err;
    for (const auto& m : cm.matches) {
      Eigen::Vector3d world;
      if (!satloc_test::ray_hit(the_scene(), cam, d.poses[0], m.left_prev.x(), m.left_prev.y(), world)) continue;
      const Eigen::Vector4d p0 = odo::project(cam, d.poses[0].inverse() * world);
      const Eigen::Vector4d p1 = odo::project(cam, d.poses[1].inverse() * world);
      err.push_back(std::max({(Eigen::Vector2d(p0[2], p0[3]) - m.right_prev).norm(),
                              (Eigen::Vector2d(p1[0], p1[1]) - m.left_curr).norm(),
                              (Eigen::Vector2d(p1[2], p1[3]) - m.right_curr).norm()}));
    }
    ASSERT_GT(err.size(), 200u);
    std::sort(err.begin(), err.end());
    // Translation-only Lucas-Kanade: about 0.1 px on stereo, 0.2-0.3 px on temporal
    // matches, up to 1 px on the near ground that grows 25 % between the frames.
    EXPECT_LT(err[err.size() / 2], 0.35) << "median error of sub-pixel matches, predicted=" << predicted;
    // Without a prediction the wide windows admit some false circles (RANSAC removes them).
    if (predicted) {
      EXPECT_LT(err[err.size() * 9 / 10], 1.5) << "90th percentile";
    }
  }
  // Rectification check: about 0 for this pair, the row shift for a shifted right image.
  EXPECT_LT(odo::median_row_disparity(f0.left_features, f0.right_features, mp), 0.5);
  cv::Mat shifted;
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 0, 0, 1, 7);
  cv::warpAffine(d.pairs[0].second, shifted, shift, kSize);
  EXPECT_NEAR(odo::median_row_disparity(f0.left_features, odo::detect_features(shifted, fp), mp), 7.0, 1.0);
}

TEST(OdometryPipeline, RecoversKnownForwardMotionAndYaw) {
  const int frames = 10;
  const Drive d = make_drive(frames, 1.0, 1.5);  // 1 m and 1.5 degrees left per frame at 10 Hz
  odo::StereoOdometry vo(bumblebee2());
  odo::FrameResult last;
  for (int k = 0; k < frames; ++k) {
    const odo::FrameResult r = vo.process(d.pairs[k].first, d.pairs[k].second, 0.1 * k);
    last = r;
    EXPECT_EQ(r.first, k == 0);
    EXPECT_FALSE(r.lost) << "frame " << k;
    if (k == 0) continue;
    EXPECT_GT(r.inliers, 100) << "frame " << k;
    const Eigen::Isometry3d truth = d.poses[k - 1].inverse() * d.poses[k];
    EXPECT_NEAR(r.increment.translation().z(), 1.0, 0.01) << "frame " << k;
    EXPECT_NEAR(yaw_deg(r.increment), 1.5, 0.05) << "frame " << k;
    EXPECT_LT((r.increment.translation() - truth.translation()).norm(), 0.015) << "frame " << k;
    EXPECT_GT(r.covariance(2, 2), 0.0);
  }
  const Eigen::Isometry3d end = vo.pose();
  const double distance = 1.0 * (frames - 1);
  EXPECT_LT((end.translation() - d.poses.back().translation()).norm(), 0.01 * distance);
  EXPECT_NEAR(yaw_deg(end), yaw_deg(d.poses.back()), 0.2);
  // The Kalman velocity follows the 10 m/s drive.
  EXPECT_NEAR(last.velocity[2], 10.0, 0.2);
  EXPECT_NEAR(last.velocity[4], -1.5 * M_PI / 180.0 / 0.1, 0.01);  // yaw rate about camera y
}

TEST(OdometryPipeline, BlankFrameIsLostPredictedAndRecovered) {
  const int frames = 9;
  const Drive d = make_drive(frames, 1.0, 0.0);
  odo::StereoOdometry vo(bumblebee2());
  const cv::Mat blank(kSize, CV_8UC1, cv::Scalar(128));
  double before_z = 0.0;
  for (int k = 0; k < frames; ++k) {
    const bool is_blank = k == 4;
    const odo::FrameResult r =
        vo.process(is_blank ? blank : d.pairs[k].first, is_blank ? blank : d.pairs[k].second, 0.1 * k);
    EXPECT_EQ(r.lost, is_blank) << "frame " << k;
    if (k == 3) before_z = r.pose.translation().z();
    if (is_blank) {
      EXPECT_EQ(r.inliers, 0);
      // The filter predicts the 10 m/s motion through the blank frame.
      EXPECT_NEAR(r.pose.translation().z() - before_z, 1.0, 0.1);
      EXPECT_NEAR(r.velocity[2], 10.0, 0.5);
    }
  }
  // The frame after the blank one is measured against the last good one, so the
  // prediction's error does not stay in the pose.
  EXPECT_LT((vo.pose().translation() - d.poses.back().translation()).norm(), 0.01 * (frames - 1));
}

// A second of lost frames (a tunnel, glare) is bridged at the last tracked velocity. The
// filter's own prediction carries its acceleration too: at the start of a turn it went on
// turning faster and faster, 40 degrees in a second on ci_small's fault suite.
TEST(OdometryPipeline, LostFramesAreBridgedAtTheLastTrackedVelocity) {
  const satloc_test::Scene& scene = the_scene();
  odo::StereoOdometry vo(bumblebee2());
  const cv::Mat blank(kSize, CV_8UC1, cv::Scalar(128));
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  odo::FrameResult r;
  for (int k = 0; k < 6; ++k) {  // the turn sharpens: 0, 0.4, 0.8, ... 2.0 degrees a frame
    if (k > 0) pose = pose * increment(1.0, 0.0, 0.4 * k);
    const auto pair = render_pair(scene, bumblebee2(), kSize, pose);
    r = vo.process(pair.first, pair.second, 0.1 * k);
    ASSERT_FALSE(r.lost) << "frame " << k;
  }
  const double rate_deg = -r.velocity[4] * 0.1 * 180.0 / M_PI;  // the tracked yaw rate, degrees a frame
  EXPECT_GT(rate_deg, 1.0);
  std::vector<double> steps;
  for (int k = 6; k < 16; ++k) {
    r = vo.process(blank, blank, 0.1 * k);
    ASSERT_TRUE(r.lost) << "frame " << k;
    steps.push_back(yaw_deg(r.increment));
  }
  for (const double step : steps) EXPECT_NEAR(step, rate_deg, 0.01);
}

// The urban drive's catastrophic steps (bench/vo_frames.py + satloc_vo_replay): a turn ends,
// the constant-acceleration prediction keeps turning, the narrow windows miss the true
// positions by more than their radius, and what matches inside them is a periodic facade one
// window-spacing off: a false, self-consistent motion. Here: 3 degrees a frame for 5 frames
// (43 px a frame), then straight on, towards a facade of 45-px windows.
TEST(OdometryPipeline, WrongPredictionOnPeriodicFacadeFallsBackToWideWindows) {
  const satloc_test::Scene scene = satloc_test::facade_scene();
  const int frames = 8;
  std::vector<Eigen::Isometry3d> poses{Eigen::Isometry3d::Identity()};
  for (int k = 1; k < frames; ++k) poses.push_back(poses.back() * increment(0.5, 0.0, k <= 5 ? 3.0 : 0.0));
  std::vector<std::pair<cv::Mat, cv::Mat>> pairs;
  for (const auto& pose : poses) pairs.push_back(render_pair(scene, bumblebee2(), kSize, pose));

  // worst translation error (m) over the frames after the turn, and whether any was retried
  const auto run = [&](const odo::OdometryParams& params, bool& retried) {
    odo::StereoOdometry vo(bumblebee2(), params);
    double worst = 0.0;
    retried = false;
    for (int k = 0; k < frames; ++k) {
      const odo::FrameResult r = vo.process(pairs[k].first, pairs[k].second, 0.1 * k);
      EXPECT_FALSE(r.lost) << "frame " << k;
      if (k < 6) continue;
      const Eigen::Isometry3d truth = poses[k - 1].inverse() * poses[k];
      worst = std::max(worst, (r.increment.translation() - truth.translation()).norm());
      retried = retried || r.wide_retry;
      if (params.retry_window_fraction < 1.0) {
        EXPECT_NEAR(yaw_deg(r.increment), 0.0, 0.05) << "frame " << k;
      }
    }
    return worst;
  };
  odo::OdometryParams params;
  bool retried = false;
  EXPECT_LT(run(params, retried), 0.02);
  EXPECT_TRUE(retried) << "the predicted windows should have been distrusted";
  // The control: trusting the predicted windows reproduces the failure (a metre-scale step).
  params.retry_window_fraction = 1e9;
  EXPECT_GT(run(params, retried), 0.5);
  EXPECT_FALSE(retried);
}

TEST(OdometryPipeline, BadInputIsRejected) {
  odo::StereoCamera bad = bumblebee2();
  bad.baseline = 0.0;
  EXPECT_THROW(odo::StereoOdometry vo(bad), std::invalid_argument);
  odo::StereoOdometry vo(bumblebee2());
  const cv::Mat grey(kSize, CV_8UC1, cv::Scalar(0));
  EXPECT_THROW(vo.process(cv::Mat(kSize, CV_8UC3), grey, 0.0), std::invalid_argument);
  EXPECT_THROW(vo.process(grey, cv::Mat(cv::Size(640, 480), CV_8UC1), 0.0), std::invalid_argument);
  vo.process(grey, grey, 1.0);
  EXPECT_THROW(vo.process(grey, grey, 0.5), std::invalid_argument);  // time went backwards
  vo.reset();
  EXPECT_TRUE(vo.process(grey, grey, 0.5).first);
}
