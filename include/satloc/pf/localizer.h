#pragma once
/// @file
/// One frame of satloc's localization, ROS-free: the particle filter's predict / weigh /
/// resample cycle, then the online estimate (mode tracking) and, on demand, the smoothed
/// one (ancestry backtrack). The pf_localizer node wraps this class.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "satloc/pf/estimate.h"
#include "satloc/pf/particle_filter.h"

namespace satloc::pf {

struct LocalizerParams {
  PfParams pf;
  ModeParams modes;
};

/// The observations of one frame.
struct FrameInput {
  double stamp = 0.0;
  OdometryStep step;
  std::vector<Eigen::Vector2f> top_view;  ///< feature cells in base_link (m); may be empty
  std::optional<Eigen::Vector3d> gps;     ///< map x, y and std dev (m), when a fix came
};

using StampedPath = std::vector<std::pair<double, Pose2>>;

class Localizer {
 public:
  explicit Localizer(const LocalizerParams& params);

  void setMap(std::shared_ptr<const PfMap> map) { filter_.setMap(std::move(map)); }
  /// Replaces the filter's parameters at run time (the state stays). @throws as pf::validate.
  void setPfParams(const PfParams& params) { filter_.setParams(params); }
  /// Known and global initialization (see ParticleFilter). A negative speed `v` means
  /// unknown: the particles take the speed of the first VO step.
  void initKnown(double stamp, const Pose2& mean, const Eigen::Matrix3d& cov, double v, std::size_t count);
  void initGlobal(double stamp, double v, std::size_t count);
  bool initialized() const { return filter_.initialized(); }

  /// One frame. @throws as ParticleFilter::predict.
  void update(const FrameInput& input);

  /// The online estimate (valid once initialized) and its covariance (x, y, theta).
  Pose2 online() const { return tracker_.pose(); }
  Eigen::Matrix3d onlineCovariance() const { return tracker_.covariance(); }
  /// The online estimates so far, one per frame.
  const StampedPath& onlinePath() const { return online_path_; }
  /// The smoothed path: the lineage of the heaviest particle of the last frame.
  StampedPath smoothedPath() const { return filter_.smoothedPath(); }
  /// Writes both TUM files atomically. @throws std::runtime_error naming the file.
  void writeTrajectories(const std::string& online_tum, const std::string& smoothed_tum) const;

  const ParticleFilter& filter() const { return filter_; }
  const ModeTracker& tracker() const { return tracker_; }

 private:
  void estimate(OdometryStep step);

  LocalizerParams params_;
  ParticleFilter filter_;
  ModeTracker tracker_;
  StampedPath online_path_;
  bool speed_from_vo_ = false;  ///< the next update sets the particles' speed from its VO step
};

}  // namespace satloc::pf
