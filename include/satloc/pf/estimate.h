#pragma once
/// @file
/// The online estimate (DESIGN §6): the heaviest modes of the particle set, each tracked by
/// a Kalman filter on (x, y, theta), and a switching rule with hysteresis so that the
/// output does not jump between modes of similar weight.

#include <Eigen/Core>
#include <vector>

#include "satloc/pf/motion.h"

namespace satloc::pf {

/// One mode of the particle set: its weighted mean, covariance and total weight.
struct Mode {
  Pose2 mean;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  double weight = 0.0;
};

struct ModeParams {
  int max_modes = 3;              ///< modes extracted per frame
  double cell_m = 4.0;            ///< coarse grid cell used to find mode seeds (m)
  double radius_m = 6.0;          ///< particles within this distance of a seed form its mode (m)
  double gate_m = 8.0;            ///< a mode within this distance of a track updates it (m)
  double switch_ratio = 2.0;      ///< another track must outweigh the active one by this factor ...
  int switch_frames = 5;          ///< ... for this many consecutive frames before the output switches
  int max_missed = 10;            ///< a track not seen for this many frames is dropped
  double process_xy_m = 0.3;      ///< Kalman process noise per frame (m)
  double process_theta_rad = 0.02;///< Kalman process noise per frame (rad)
  double measurement_floor_m = 0.3;     ///< lower bound on the mode's position std dev (m)
  double measurement_floor_rad = 0.01;  ///< lower bound on the mode's heading std dev (rad)
};

/// The heaviest modes of weighted particles (weights normalized), heaviest first.
std::vector<Mode> extractModes(const Particles& particles, const std::vector<double>& weights,
                               const ModeParams& params);

/// Tracks modes over frames and gives the online estimate.
class ModeTracker {
 public:
  explicit ModeTracker(const ModeParams& params = {}) : params_(params) {}

  /// One frame: moves every track by the odometry step (Kalman prediction), then updates the
  /// tracks with this frame's modes and applies the switching rule.
  void update(const OdometryStep& step, const std::vector<Mode>& modes);

  /// True once a track exists.
  bool valid() const { return active_ >= 0; }
  /// The estimate: the active track's state and covariance (x, y, theta).
  Pose2 pose() const;
  Eigen::Matrix3d covariance() const;
  /// The number of times the output switched track.
  int switches() const { return switches_; }
  void reset();

 private:
  struct Track {
    Eigen::Vector3d state;
    Eigen::Matrix3d cov;
    double weight;
    int missed;
    int id;
  };
  /// Re-finds the active track (by id) after tracks died, then applies the switching rule.
  void switchActive(int active_id);

  ModeParams params_;
  std::vector<Track> tracks_;
  int active_ = -1;        ///< index into tracks_
  int challenger_id_ = -1; ///< the track currently outweighing the active one
  int challenger_frames_ = 0;
  int next_id_ = 0;
  int switches_ = 0;
};

}  // namespace satloc::pf
