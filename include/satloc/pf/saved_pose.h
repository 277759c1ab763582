#pragma once
/// @file
/// The filter's last saved pose, and how a restarted filter resumes from it (amcl's
/// save_pose_rate and ~initial_pose_*): a pf_localizer killed and respawned mid-drive starts
/// around where its predecessor was, instead of waiting for an initialpose.

#include <Eigen/Core>
#include <optional>
#include <string>

#include "satloc/pf/localizer.h"
#include "satloc/pf/motion.h"

namespace satloc::pf {

/// One saved estimate.
struct SavedPose {
  double stamp = 0.0;                                ///< the frame's stamp (s, the drive's clock)
  Pose2 pose;                                        ///< the online estimate in map
  Eigen::Matrix3d cov = Eigen::Matrix3d::Identity(); ///< its covariance in (x, y, theta)
  double speed_mps = 0.0;                            ///< the particles' weighted mean speed
  /// VO's odom -> base_link at `stamp`, if known: with it, a successor that finds VO still
  /// running carries the pose across the gap by VO's own motion.
  std::optional<Pose2> odom;
};

/// The localizer's current estimate as a SavedPose (without odom). Valid once initialized.
SavedPose snapshot(const Localizer& localizer);

/// @throws std::invalid_argument naming the field: a value that is not finite, a covariance
/// that is not symmetric positive definite, or a negative speed.
void validate(const SavedPose& saved);

/// One record as YAML text (the file format; stamp, x, y, yaw, covariance row-major, speed,
/// and odom [x, y, yaw] when known).
std::string formatSavedPose(const SavedPose& saved);
/// The record of formatSavedPose, validated.
/// @throws std::invalid_argument naming the missing or bad field.
SavedPose parseSavedPose(const std::string& yaml_text);
/// Writes formatSavedPose to a temporary file beside `path`, then renames it over `path`.
/// @throws std::runtime_error naming the file.
void writeSavedPoseAtomic(const std::string& path, const SavedPose& saved);
/// @throws std::runtime_error naming the file and what is wrong with it.
SavedPose readSavedPose(const std::string& path);

struct ResumeParams {
  /// A saved pose older than this (s, of the drive's clock) is not used: the car may be
  /// anywhere by then. A pose from the future (a stamp after the first frame) belongs to
  /// another run and is never used.
  double max_age_s = 30.0;
  /// The position std dev grows by this much per second of age (m/s), the heading's by
  /// sigma_growth_yaw_rps (rad/s), on top of the saved covariance.
  double sigma_growth_xy_mps = 1.0;
  double sigma_growth_yaw_rps = 0.05;
  /// Without VO's motion across the gap the pose is dead-reckoned at the saved speed and
  /// heading; the bends it misses add this share of the distance to the position std dev.
  double dead_reckoning_share = 0.25;
  /// VO's motion across the gap is trusted only if its mean speed is below this (m/s): a VO
  /// that restarted too (its odom back at the origin) moves the car implausibly far.
  double max_odom_speed_mps = 60.0;
};

/// @throws std::invalid_argument naming the first parameter out of range.
void validate(const ResumeParams& params);

/// Where a restarted filter starts (initialize as known around mean with cov).
struct ResumeStart {
  Pose2 mean;
  Eigen::Matrix3d cov;
  double speed_mps = 0.0;
  double age_s = 0.0;       ///< stamp - saved.stamp
  bool by_odom = false;     ///< carried by VO's motion (else dead-reckoned)
  double moved_m = 0.0;     ///< distance carried across the gap
};

/// The start of a filter resuming at `stamp` from `saved`, given VO's odom -> base_link at
/// `stamp` (if known).
/// @throws std::invalid_argument with the reason (too old, from the future) when the saved
/// pose must not be used.
ResumeStart resumeStart(const SavedPose& saved, double stamp, const std::optional<Pose2>& odom_now,
                        const ResumeParams& params);

}  // namespace satloc::pf
