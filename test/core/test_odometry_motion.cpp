// Motion fit on synthetic stereo points with a known 6-DOF motion.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include "satloc/odometry/motion.h"

using satloc::odometry::estimate_motion;
using satloc::odometry::MotionParams;
using satloc::odometry::project;
using satloc::odometry::StereoCamera;
using satloc::odometry::StereoMatch;

namespace {

StereoCamera rig() {
  StereoCamera c;
  c.fx = c.fy = 817.0;
  c.cx = 512.0;
  c.cy = 384.0;
  c.baseline = 0.12;
  return c;
}

// The camera pose at t in the camera frame at t-1: 1.3 m forward, a 2 degree turn, a little
// of every other degree of freedom.
Eigen::Isometry3d true_increment() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(0.035, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(0.004, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(-0.003, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.05, -0.02, 1.3);
  return T;
}

struct Synthetic {
  std::vector<StereoMatch> matches;
  std::set<int> outliers;
};

// Points in a road-like volume, projected at t-1 and at t (after the motion), with noise
// and a share of the t observations replaced by random pixels.
Synthetic make_matches(const StereoCamera& c, const Eigen::Isometry3d& inc, int n, double noise_px,
                       double outlier_share, double depth_scale, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(-8.0, 8.0), uy(-2.0, 1.6), uz(4.0, 35.0), upx(0.0, 1000.0);
  std::normal_distribution<double> noise(0.0, noise_px);
  std::bernoulli_distribution is_outlier(outlier_share);
  const Eigen::Isometry3d to_t = inc.inverse();
  Synthetic s;
  while (static_cast<int>(s.matches.size()) < n) {
    const Eigen::Vector3d X(ux(rng) * depth_scale, uy(rng), uz(rng) * depth_scale);
    const Eigen::Vector3d Xt = to_t * X;
    const Eigen::Vector4d a = project(c, X), b = project(c, Xt);
    if (Xt.z() < 1.0 || a[0] < 0 || a[0] > 1023 || b[0] < 0 || b[0] > 1023 || a[1] < 0 || a[1] > 767 ||
        b[1] < 0 || b[1] > 767)
      continue;
    StereoMatch m;
    m.left_prev = {a[0] + noise(rng), a[1] + noise(rng)};
    m.right_prev = {a[2] + noise(rng), m.left_prev.y()};
    m.left_curr = {b[0] + noise(rng), b[1] + noise(rng)};
    m.right_curr = {b[2] + noise(rng), m.left_curr.y()};
    if (m.left_prev.x() - m.right_prev.x() < 0.5) continue;
    if (is_outlier(rng)) {
      // A wrong temporal match: the point "moved" somewhere unrelated (e.g. a passing car).
      // It lands 5 to 40 px away from its true position, in any direction.
      const double angle = upx(rng) * 2.0 * M_PI / 1000.0, shift = 5.0 + upx(rng) * 0.035;
      m.left_curr += shift * Eigen::Vector2d(std::cos(angle), std::sin(angle));
      m.right_curr = {m.left_curr.x() - (b[0] - b[2]) * (0.5 + upx(rng) / 1000.0), m.left_curr.y()};
      s.outliers.insert(static_cast<int>(s.matches.size()));
    }
    s.matches.push_back(m);
  }
  return s;
}

double rotation_error_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / M_PI;
}

}  // namespace

TEST(OdometryMotion, NoiseFreeMotionRecoveredTo1e6) {
  const StereoCamera c = rig();
  const Synthetic s = make_matches(c, true_increment(), 150, 0.0, 0.0, 1.0, 1);
  const auto est = estimate_motion(s.matches, c, MotionParams());
  ASSERT_TRUE(est.ok);
  EXPECT_EQ(est.inliers.size(), s.matches.size());
  EXPECT_LT((est.increment.translation() - true_increment().translation()).norm(), 1e-6);
  EXPECT_LT((est.increment.linear() - true_increment().linear()).norm(), 1e-6);
  EXPECT_LT(est.rms_px, 1e-6);
}

TEST(OdometryMotion, NoiseAndThirtyPercentOutliers) {
  // Stated tolerance at 0.5 px noise, 30 % outliers, 400 points at 4-35 m: 1 cm and
  // 0.05 degree per frame; the outliers rejected, >= 95 % of the inliers kept.
  const StereoCamera c = rig();
  const Synthetic s = make_matches(c, true_increment(), 400, 0.5, 0.3, 1.0, 2);
  ASSERT_GT(s.outliers.size(), 90u);
  MotionParams params;
  params.inlier_threshold_px = 2.0;  // 4 sigma of this test's 0.5 px noise
  const auto est = estimate_motion(s.matches, c, params);
  ASSERT_TRUE(est.ok);
  EXPECT_LT((est.increment.translation() - true_increment().translation()).norm(), 0.01);
  EXPECT_LT(rotation_error_deg(est.increment, true_increment()), 0.05);
  int outliers_kept = 0;
  for (int i : est.inliers) outliers_kept += s.outliers.count(i) ? 1 : 0;
  // A few "outliers" of far points fall inside their own depth uncertainty and are
  // geometrically indistinguishable from inliers; at most 4 % of them may survive.
  EXPECT_LE(outliers_kept, static_cast<int>(0.04 * static_cast<double>(s.outliers.size())));
  const double true_inliers = static_cast<double>(s.matches.size() - s.outliers.size());
  EXPECT_GE(static_cast<double>(est.inliers.size() - static_cast<std::size_t>(outliers_kept)), 0.95 * true_inliers);
  EXPECT_NEAR(est.rms_px, 0.5, 0.15);  // per-coordinate RMS of the inliers ~ the noise
}

TEST(OdometryMotion, CovarianceMatchesTheScatterOfRepeatedFits) {
  // The covariance comes from the fit: over 40 noisy draws, the observed forward error
  // spread agrees with the predicted standard deviation within a factor 1.6.
  const StereoCamera c = rig();
  double predicted_var = 0.0, observed_var = 0.0;
  const int runs = 40;
  for (int k = 0; k < runs; ++k) {
    const Synthetic s = make_matches(c, true_increment(), 200, 0.5, 0.0, 1.0, 100 + k);
    MotionParams params;
    params.inlier_threshold_px = 2.0;  // 4 sigma of this test's 0.5 px noise: no inlier is cut off
    const auto est = estimate_motion(s.matches, c, params);
    ASSERT_TRUE(est.ok);
    // error e with true = est * exp(e): translation part in the camera frame at t
    const Eigen::Isometry3d e = est.increment.inverse() * true_increment();
    observed_var += e.translation().z() * e.translation().z() / runs;
    predicted_var += est.covariance(2, 2) / runs;
  }
  const double ratio = std::sqrt(observed_var / predicted_var);
  EXPECT_GT(ratio, 1.0 / 1.6);
  EXPECT_LT(ratio, 1.6);
}

TEST(OdometryMotion, CovarianceGrowsWithDistanceAndFewerPoints) {
  const StereoCamera c = rig();
  const auto fit = [&](int n, double depth_scale) {
    const Synthetic s = make_matches(c, true_increment(), n, 0.5, 0.0, depth_scale, 5);
    const auto est = estimate_motion(s.matches, c, MotionParams());
    EXPECT_TRUE(est.ok);
    return est.covariance;
  };
  const auto near = fit(300, 1.0);
  const auto far = fit(300, 2.5);
  const auto few = fit(40, 1.0);
  const auto trans = [](const satloc::odometry::Matrix6d& m) { return m.topLeftCorner<3, 3>().trace(); };
  const auto rot = [](const satloc::odometry::Matrix6d& m) { return m.bottomRightCorner<3, 3>().trace(); };
  EXPECT_GT(trans(far), 2.0 * trans(near));
  EXPECT_GT(trans(few), 2.0 * trans(near));
  EXPECT_GT(rot(few), 2.0 * rot(near));
  EXPECT_GT(near.diagonal().minCoeff(), 0.0);
}

TEST(OdometryMotion, TooFewMatchesFails) {
  const StereoCamera c = rig();
  const Synthetic s = make_matches(c, true_increment(), 8, 0.0, 0.0, 1.0, 3);
  EXPECT_FALSE(estimate_motion(s.matches, c, MotionParams()).ok);
  StereoCamera bad = c;
  bad.baseline = 0.0;
  const Synthetic t = make_matches(c, true_increment(), 50, 0.0, 0.0, 1.0, 3);
  EXPECT_FALSE(estimate_motion(t.matches, bad, MotionParams()).ok);
}

TEST(OdometryMotion, TriangulateAndProjectAreInverse) {
  const StereoCamera c = rig();
  const Eigen::Vector3d X(1.5, -0.4, 12.0);
  const Eigen::Vector4d p = project(c, X);
  EXPECT_NEAR(p[0] - p[2], c.fx * c.baseline / X.z(), 1e-9);  // disparity = f B / Z
  const Eigen::Vector3d Y = satloc::odometry::triangulate(c, {p[0], p[1]}, {p[2], p[3]});
  EXPECT_LT((X - Y).norm(), 1e-9);
}

TEST(OdometryMotion, WrongMatchEndingBehindTheCameraIsIgnored) {
  // A point 1.3 m away, driven past by the 1.3 m step: it must neither fail the fit nor
  // count as an inlier (ci_small frame 119 was lost this way).
  const StereoCamera c = rig();
  Synthetic s = make_matches(c, true_increment(), 60, 0.2, 0.0, 1.0, 9);
  // At t it sits 1.5 mm in front of the camera: a linearized whitening would call any
  // observation of it an inlier.
  const Eigen::Vector3d X0 = true_increment() * Eigen::Vector3d(0.3, 0.2, 0.0015);
  const Eigen::Vector4d p0 = project(c, X0);
  StereoMatch bad;
  bad.left_prev = {p0[0], p0[1]};
  bad.right_prev = {p0[2], p0[3]};
  bad.left_curr = {600.0, 500.0};
  bad.right_curr = {560.0, 500.0};
  s.matches.push_back(bad);
  const auto est = estimate_motion(s.matches, c, MotionParams());
  ASSERT_TRUE(est.ok);
  EXPECT_EQ(std::count(est.inliers.begin(), est.inliers.end(), 60), 0);
  EXPECT_LT((est.increment.translation() - true_increment().translation()).norm(), 0.02);
}
