#include "satloc/odometry/stereo_odometry.h"

#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

namespace satloc {
namespace odometry {

Matrix6d adjoint(const Eigen::Isometry3d& T) {
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Vector3d t = T.translation();
  Eigen::Matrix3d tx;
  tx << 0.0, -t.z(), t.y(), t.z(), 0.0, -t.x(), -t.y(), t.x(), 0.0;
  Matrix6d A = Matrix6d::Zero();
  A.topLeftCorner<3, 3>() = R;
  A.topRightCorner<3, 3>() = tx * R;
  A.bottomRightCorner<3, 3>() = R;
  return A;
}

StereoOdometry::StereoOdometry(const StereoCamera& camera, const OdometryParams& params)
    : camera_(camera), params_(params), kf_(params.kalman) {
  if (!camera_.valid()) {
    throw std::invalid_argument("StereoOdometry: camera needs fx, fy and baseline > 0 (got fx=" +
                                std::to_string(camera.fx) + ", fy=" + std::to_string(camera.fy) +
                                ", baseline=" + std::to_string(camera.baseline) + ")");
  }
}

void StereoOdometry::reset() {
  kf_.reset();
  has_reference_ = false;
  lost_in_row_ = 0;
  bridge_velocity_ = Vector6d::Zero();
  reference_ = StereoFrame();
  pose_ = reference_pose_ = Eigen::Isometry3d::Identity();
  pose_covariance_ = reference_pose_covariance_ = Matrix6d::Zero();
}

void StereoOdometry::set_vehicle(const Eigen::Isometry3d& base_from_camera) {
  base_from_camera_ = base_from_camera;
  have_vehicle_ = true;
}

bool StereoOdometry::judge_fit(const Eigen::Isometry3d& increment, Matrix6d* covariance, double dt,
                               const Vector6d& velocity_before, FrameResult& result) const {
  if (have_vehicle_ && params_.car.enabled) {
    const Eigen::Isometry3d& B = base_from_camera_;
    const Matrix6d AdB = adjoint(B);
    const double previous = kf_.initialized() ? (AdB * velocity_before)(0) : std::nan("");
    result.car = check_car_step(B * increment * B.inverse(), AdB * *covariance * AdB.transpose(), dt, previous,
                                params_.car);
    if (!result.car.ok) {
      result.rejected = true;
      return false;
    }
  }
  if (kf_.initialized() && params_.agreement_chi2 > 0.0) {
    const Vector6d innovation = increment_to_velocity(increment, dt) - kf_.velocity();
    const Matrix6d S = kf_.velocity_covariance() + *covariance / (dt * dt);
    result.agreement_d2 = innovation.dot(S.ldlt().solve(innovation));
    if (result.agreement_d2 > params_.agreement_chi2) {
      result.widened = result.agreement_d2 / params_.agreement_chi2;
      *covariance *= result.widened;
    }
  }
  return true;
}

void StereoOdometry::set_reference(const StereoFrame& frame, double stamp) {
  reference_ = frame;
  reference_stamp_ = stamp;
  reference_pose_ = pose_;
  reference_pose_covariance_ = pose_covariance_;
  has_reference_ = true;
}

namespace {

// Fraction of the matches whose point (triangulated at t-1) the fitted increment puts, in the
// left image at t, farther than max_px from where the predicted increment puts it.
double fraction_beyond(const std::vector<StereoMatch>& matches, const StereoCamera& camera,
                       const Eigen::Isometry3d& fit, const Eigen::Isometry3d& prediction, double max_px) {
  if (matches.empty()) return 0.0;
  const Eigen::Isometry3d to_fit = fit.inverse(), to_prediction = prediction.inverse();
  int beyond = 0;
  for (const StereoMatch& m : matches) {
    const Eigen::Vector3d X = triangulate(camera, m.left_prev, m.right_prev);
    const Eigen::Vector3d a = to_fit * X, b = to_prediction * X;
    // A point that either motion puts behind the camera cannot have been matched in a window.
    if (a.z() <= 0.0 || b.z() <= 0.0) {
      ++beyond;
      continue;
    }
    const Eigen::Vector4d pa = project(camera, a), pb = project(camera, b);
    if ((pa.head<2>() - pb.head<2>()).norm() > max_px) ++beyond;
  }
  return static_cast<double>(beyond) / static_cast<double>(matches.size());
}

}  // namespace

// Matches the reference against the current frame and fits the motion. The narrow windows
// around the prediction are only a valid search if the fitted motion keeps the points inside
// them; when it does not (or the fit fails), the wide windows are searched instead.
MotionEstimate StereoOdometry::measure(const StereoFrame& curr, const Eigen::Isometry3d* prediction,
                                       FrameResult& result) const {
  const Eigen::Isometry3d guess = prediction ? *prediction : Eigen::Isometry3d::Identity();
  CircularMatches cm = circular_match(reference_, curr, camera_, params_.matching, prediction);
  MotionEstimate est = estimate_motion(cm.matches, camera_, params_.motion, guess);
  result.prediction = guess;
  result.predicted = prediction != nullptr;
  if (prediction != nullptr &&
      (!est.ok || fraction_beyond(cm.matches, camera_, est.increment, guess,
                                  params_.retry_window_fraction * params_.matching.predicted_search_radius_px) > 0.1)) {
    cm = circular_match(reference_, curr, camera_, params_.matching, nullptr);
    est = estimate_motion(cm.matches, camera_, params_.motion, guess);
    result.wide_retry = true;
  }
  if (params_.keep_matches) {
    result.fit_matches = cm.matches;
    result.fit_inliers = est.inliers;
  }
  result.circles_closed = cm.circles_closed;
  result.matches = static_cast<int>(cm.matches.size());
  result.inliers = est.ok ? static_cast<int>(est.inliers.size()) : 0;
  result.rms_px = est.rms_px;
  return est;
}

FrameResult StereoOdometry::process(const cv::Mat& left, const cv::Mat& right, double stamp) {
  const auto t0 = std::chrono::steady_clock::now();
  if (left.type() != CV_8UC1 || right.type() != CV_8UC1) {
    throw std::invalid_argument("StereoOdometry: images must be 8-bit grey (CV_8UC1)");
  }
  if (left.size() != right.size()) {
    throw std::invalid_argument("StereoOdometry: left and right images differ in size");
  }
  if (has_reference_ && left.size() != reference_.left.size()) {
    throw std::invalid_argument("StereoOdometry: image size changed; reset first");
  }
  if (has_reference_ && !(stamp > last_stamp_)) {
    throw std::invalid_argument("StereoOdometry: stamp " + std::to_string(stamp) +
                                " does not follow the previous one (" + std::to_string(last_stamp_) + ")");
  }
  FrameResult result;
  StereoFrame curr{left.clone(), right.clone(), detect_features(left, params_.features),
                   detect_features(right, params_.features)};
  result.features_left = static_cast<int>(curr.left_features.size());
  if (params_.check_rectification) {
    result.row_disparity_px = median_row_disparity(curr.left_features, curr.right_features, params_.matching);
  }
  if (!has_reference_) {
    set_reference(curr, stamp);
    last_stamp_ = stamp;
    result.first = true;
    result.pose = pose_;
  } else {
    result.dt = stamp - last_stamp_;
    const Vector6d velocity_before = kf_.velocity();
    kf_.predict(result.dt);
    const double dt_reference = stamp - reference_stamp_;
    const bool predict = params_.use_prediction && kf_.initialized();
    const Eigen::Isometry3d prediction = velocity_to_increment(
        params_.predict_with_acceleration ? kf_.velocity() : velocity_before, dt_reference);
    MotionEstimate est = measure(curr, predict ? &prediction : nullptr, result);
    const Eigen::Isometry3d previous = pose_;
    if (est.ok && judge_fit(est.increment, &est.covariance, dt_reference, velocity_before, result)) {
      kf_.update(increment_to_velocity(est.increment, dt_reference), est.covariance / (dt_reference * dt_reference));
      const Eigen::Isometry3d step =
          params_.use_filtered_motion ? velocity_to_increment(kf_.velocity(), dt_reference) : est.increment;
      const Matrix6d A = adjoint(step.inverse());
      pose_ = reference_pose_ * step;
      pose_covariance_ = A * reference_pose_covariance_ * A.transpose() + est.covariance;
      result.covariance = est.covariance;
      lost_in_row_ = 0;
      bridge_velocity_ = kf_.velocity();
      set_reference(curr, stamp);
    } else {
      // Lost: integrate the last tracked velocity; the filter's growing covariance says how
      // unsure that is.
      result.lost = true;
      const Eigen::Isometry3d step = velocity_to_increment(bridge_velocity_, result.dt);
      const Matrix6d A = adjoint(step.inverse());
      result.covariance = kf_.velocity_covariance() * result.dt * result.dt;
      pose_ = pose_ * step;
      pose_covariance_ = A * pose_covariance_ * A.transpose() + result.covariance;
      if (++lost_in_row_ > params_.max_frames_bridged) set_reference(curr, stamp);
    }
    result.increment = previous.inverse() * pose_;
    last_stamp_ = stamp;
  }
  result.pose = pose_;
  result.pose_covariance = pose_covariance_;
  result.velocity = kf_.velocity();
  result.velocity_covariance = kf_.velocity_covariance();
  result.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace odometry
}  // namespace satloc
