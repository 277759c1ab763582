/**
 * @file motion.h
 * @brief Ego-motion of a rectified stereo rig from circular matches: RANSAC on minimal
 *        sets of 3 stereo points, Gauss-Newton on the stereo reprojection error, refinement
 *        on all inliers and a covariance from the final normal matrix.
 */
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace satloc {
namespace odometry {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

/** A rectified stereo pair: both cameras share the intrinsics; the right one sits at +x. */
struct StereoCamera {
  double fx = 0.0;        ///< Focal length along x (px).
  double fy = 0.0;        ///< Focal length along y (px).
  double cx = 0.0;        ///< Principal point column (px).
  double cy = 0.0;        ///< Principal point row (px).
  double baseline = 0.0;  ///< Distance between the optical centres (m), > 0.
  /** True when the focal lengths and the baseline are positive. */
  bool valid() const { return fx > 0.0 && fy > 0.0 && baseline > 0.0; }
};

/** Pixel positions of one point in the four images of a circular match. */
struct StereoMatch {
  Eigen::Vector2d left_prev;   ///< Left image at t-1 (px).
  Eigen::Vector2d right_prev;  ///< Right image at t-1 (px).
  Eigen::Vector2d left_curr;   ///< Left image at t (px).
  Eigen::Vector2d right_curr;  ///< Right image at t (px).
};

/** Parameters of the robust motion fit. */
struct MotionParams {
  int ransac_iterations = 200;         ///< Most minimal sets drawn.
  double ransac_confidence = 0.999;    ///< Stop early once an all-inlier set is this likely drawn.
  /**
   * Largest reprojection error of an inlier (px, norm of the 4 image coordinates at t),
   * after whitening by the point's expected error: the observation noise plus its
   * triangulation noise at t-1, so far points with uncertain depth are judged fairly.
   */
  double inlier_threshold_px = 1.0;
  int min_inliers = 12;                ///< Fewer inliers make the fit fail.
  int gauss_newton_iterations = 20;    ///< Most Gauss-Newton steps per fit.
  std::uint32_t seed = 42;             ///< RANSAC random seed (the fit is deterministic).
};

/** The result of a motion fit. */
struct MotionEstimate {
  bool ok = false;  ///< False when too few inliers or a degenerate geometry.
  /** Pose of the left camera at t in the left camera frame at t-1 (z forward, x right). */
  Eigen::Isometry3d increment = Eigen::Isometry3d::Identity();
  /**
   * Covariance of the increment's error e, with true = increment * exp(e), e in the order
   * (x, y, z, roll, pitch, yaw) (metres, radians) of the camera frame at t:
   * sigma^2 (J^T J)^-1 of the final (whitened) Gauss-Newton step, sigma^2 the residual
   * variance.
   */
  Matrix6d covariance = Matrix6d::Identity();
  std::vector<int> inliers;  ///< Indices into the matches.
  /** RMS of the inliers' whitened residuals: an estimate of the pixel noise (px). */
  double rms_px = 0.0;
};

/** Triangulates a point (left camera frame, m) from its rectified left and right pixels. */
Eigen::Vector3d triangulate(const StereoCamera& camera, const Eigen::Vector2d& left,
                            const Eigen::Vector2d& right);

/** Projects a point of the left camera frame into (u_left, v_left, u_right, v_right). */
Eigen::Vector4d project(const StereoCamera& camera, const Eigen::Vector3d& point);

/**
 * @brief Estimates the stereo ego-motion between t-1 and t.
 * @param matches  circular matches; their left/right disparities at t-1 must be > 0.
 * @param camera   the rectified rig.
 * @param params   RANSAC and Gauss-Newton settings.
 * @param guess    starting increment (e.g. the Kalman prediction), identity when unknown.
 */
MotionEstimate estimate_motion(const std::vector<StereoMatch>& matches, const StereoCamera& camera,
                               const MotionParams& params,
                               const Eigen::Isometry3d& guess = Eigen::Isometry3d::Identity());

}  // namespace odometry
}  // namespace satloc
