/**
 * @file stereo_odometry.h
 * @brief The stereo visual odometry pipeline (StereoScan-like): bucketed features,
 *        circular matching, RANSAC + Gauss-Newton motion, a constant-acceleration Kalman
 *        filter, and lost-frame handling.
 */
#pragma once

#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "satloc/odometry/car_check.h"
#include "satloc/odometry/features.h"
#include "satloc/odometry/kalman.h"
#include "satloc/odometry/matching.h"
#include "satloc/odometry/motion.h"

namespace satloc {
namespace odometry {

/** All parameters of the pipeline (one struct per stage). */
struct OdometryParams {
  FeatureParams features;
  MatchParams matching;
  MotionParams motion;
  KalmanParams kalman;
  /** Integrate the Kalman-filtered velocity instead of the measured increment. */
  bool use_filtered_motion = false;
  /** Predict the search windows from the Kalman velocity (else search around the same pixel). */
  bool use_prediction = true;
  /** Compute the rectification check (median row disparity) every frame. */
  bool check_rectification = true;
  /**
   * Lost frames in a row during which the last good frame stays the reference, so that a
   * single blank or blurred frame is bridged by a real measurement; after that the newest
   * frame becomes the reference.
   */
  int max_frames_bridged = 3;
  /**
   * Centre the search windows on the Kalman velocity extrapolated by its acceleration (v + a dt)
   * instead of the velocity alone. Off by default: on the urban drive the extrapolated angular
   * rates miss by twice as much (median 9.4 px against 4.9 px; 27 frames beyond 32 px against 5),
   * because the car's pitch and the ends of turns jolt from frame to frame.
   */
  bool predict_with_acceleration = false;
  /**
   * The fit from the predicted windows is distrusted, and the wide windows used instead, when
   * more than a tenth of its matched points land farther than this fraction of
   * predicted_search_radius_px from where the prediction put them: the narrow windows could not
   * have held their true positions, so what matched there is suspect (on the urban drive: a
   * periodic facade matched one window-spacing off, a false but self-consistent motion).
   */
  double retry_window_fraction = 0.75;
  /** Keep each frame's matches and inliers in FrameResult (for offline inspection). */
  bool keep_matches = false;
  /** Steps a car cannot make are rejected as lost (checked in base_link: set_vehicle). */
  CarLimits car;
  /**
   * A fit that disagrees with the Kalman prediction by a squared Mahalanobis distance above
   * this (6 dof; 22.46 is the 99.9 % quantile) is accepted with its covariance widened by
   * d^2 / agreement_chi2, so that the step is worth what its agreement says (<= 0: never, the
   * default until the worlds sweep has judged it; 22.46 is the value to try).
   */
  double agreement_chi2 = 0.0;
};

/** The result of one frame. */
struct FrameResult {
  bool first = false;  ///< The first frame after start or reset: no motion yet.
  bool lost = false;   ///< Too few inliers: the increment is the Kalman prediction.
  double dt = 0.0;     ///< Time since the previous frame (s).
  /** Pose of the left camera at t in the left camera frame at t-1. */
  Eigen::Isometry3d increment = Eigen::Isometry3d::Identity();
  /** Pose of the left camera at t in the left camera frame of the first frame. */
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  /** Covariance of the increment (x,y,z,roll,pitch,yaw of the camera at t; m, rad). */
  Matrix6d covariance = Matrix6d::Zero();
  /** Covariance of the accumulated pose, propagated increment by increment (same order, camera at t). */
  Matrix6d pose_covariance = Matrix6d::Zero();
  /** Kalman velocity (vx,vy,vz,wx,wy,wz of the camera at t; m/s, rad/s). */
  Vector6d velocity = Vector6d::Zero();
  /** Kalman velocity covariance. */
  Matrix6d velocity_covariance = Matrix6d::Zero();
  int features_left = 0;         ///< Features detected in the left image.
  int circles_closed = 0;        ///< Circular matches before bucketing.
  int matches = 0;               ///< Refined, bucketed matches given to the motion fit.
  int inliers = 0;               ///< RANSAC inliers of the final fit.
  double rms_px = 0.0;           ///< RMS reprojection error of the inliers (px).
  double row_disparity_px = -1;  ///< Median row difference of stereo matches (-1: unknown).
  double ms = 0.0;               ///< Processing time of the frame (ms).
  /** The increment the search windows were centred on (identity without a prediction). */
  Eigen::Isometry3d prediction = Eigen::Isometry3d::Identity();
  bool predicted = false;        ///< The search windows were centred on the prediction.
  bool wide_retry = false;       ///< The fit from the predicted windows was distrusted: wide windows were used.
  bool rejected = false;         ///< The fit was a step no car makes (then lost too).
  CarCheck car;                  ///< The car check of the fit (base_link; only with set_vehicle).
  double agreement_d2 = 0.0;     ///< Squared Mahalanobis distance of the fit from the prediction (0: none).
  double widened = 1.0;          ///< The factor the covariance was widened by (1: accepted as it was).
  std::vector<StereoMatch> fit_matches;  ///< The matches of the fit (only with keep_matches).
  std::vector<int> fit_inliers;          ///< Their inliers (indices; only with keep_matches).
};

/**
 * @brief Frame-to-frame stereo visual odometry.
 *
 * Feed rectified grey pairs in time order. On a lost frame the filter's prediction is
 * integrated and the frame becomes the new reference, so that tracking recovers as soon as
 * two consecutive frames match again.
 */
class StereoOdometry {
 public:
  /** @throws std::invalid_argument if the camera is not valid. */
  StereoOdometry(const StereoCamera& camera, const OdometryParams& params = OdometryParams());

  /**
   * @brief Processes one rectified pair.
   * @param left,right  8-bit grey images of the same size.
   * @param stamp       capture time (s); must increase.
   * @throws std::invalid_argument on images of the wrong type or size, or a stamp that does
   *         not increase.
   */
  FrameResult process(const cv::Mat& left, const cv::Mat& right, double stamp);

  /** Forgets the reference frame, the pose and the filter. */
  void reset();
  /** The camera's pose in base_link: from then on each fit is checked against params().car. */
  void set_vehicle(const Eigen::Isometry3d& base_from_camera);

  /** The camera model. */
  const StereoCamera& camera() const { return camera_; }
  /** The parameters. */
  const OdometryParams& params() const { return params_; }
  /** The accumulated pose. */
  const Eigen::Isometry3d& pose() const { return pose_; }

 private:
  StereoCamera camera_;
  OdometryParams params_;
  ConstantAccelerationKF kf_;
  StereoFrame reference_;
  bool has_reference_ = false;
  double reference_stamp_ = 0.0;
  double last_stamp_ = 0.0;
  int lost_in_row_ = 0;
  /// The filtered velocity at the last frame that was tracked: a loss is bridged at this
  /// constant velocity. The filter's own prediction also carries its acceleration (the jerk
  /// model), which over a second of lost frames (a tunnel, glare) had turned the car by 40 deg.
  Vector6d bridge_velocity_ = Vector6d::Zero();
  Eigen::Isometry3d reference_pose_ = Eigen::Isometry3d::Identity();
  Matrix6d reference_pose_covariance_ = Matrix6d::Zero();
  Eigen::Isometry3d pose_ = Eigen::Isometry3d::Identity();
  Matrix6d pose_covariance_ = Matrix6d::Zero();

  bool have_vehicle_ = false;
  Eigen::Isometry3d base_from_camera_ = Eigen::Isometry3d::Identity();

  void set_reference(const StereoFrame& frame, double stamp);
  /**
   * Judges a fit of dt seconds: false when it is a step no car makes; else widens
   * `covariance` by its disagreement with the Kalman prediction (velocity_before, after the
   * filter's predict). Fills result.rejected, car, agreement_d2 and widened.
   */
  bool judge_fit(const Eigen::Isometry3d& increment, Matrix6d* covariance, double dt,
                 const Vector6d& velocity_before, FrameResult& result) const;
  MotionEstimate measure(const StereoFrame& curr, const Eigen::Isometry3d* prediction, FrameResult& result) const;
};

/** The 6x6 adjoint of a pose, mapping (translation, rotation) perturbations. */
Matrix6d adjoint(const Eigen::Isometry3d& T);

}  // namespace odometry
}  // namespace satloc
