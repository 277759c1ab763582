#pragma once
/// @file
/// A node's health on /diagnostics through diagnostic_updater, as rqt_robot_monitor and
/// diagnostic_aggregator expect it: the rate and the stamps of its main input, and how many of
/// its messages the node used or refused (and the last reason).

#include <diagnostic_updater/diagnostic_updater.h>
#include <diagnostic_updater/update_functions.h>
#include <ros/ros.h>

#include <cstddef>
#include <map>
#include <memory>
#include <mutex>
#include <string>

namespace satloc {

/// Reads ~diagnostic_min_rate and ~diagnostic_max_rate (Hz, the input's acceptable rate) and
/// ~diagnostic_max_delay (s, how far a stamp may lag ROS time); publishes once a second (the
/// updater's ~diagnostic_period) under the node's private namespace, e.g. /satloc/stereo_depth.
class InputDiagnostics {
 public:
  /// `input` names the watched topic in the messages ("stereo/left/image_rect").
  /// @throws std::runtime_error naming a parameter out of range.
  InputDiagnostics(ros::NodeHandle nh, ros::NodeHandle pnh, const std::string& input);

  void received(const ros::Time& stamp);    ///< a message came: its rate and stamp are checked
  void processed();                         ///< ... and it was used
  /// ... or refused, for this reason. True when the node should log it now: each kind of reason
  /// (its text without the numbers, such as stamps) at most once in 5 s of wall time, so that a
  /// second kind of problem is not hidden behind the first's throttle.
  bool rejected(const std::string& why);

 private:
  void report(diagnostic_updater::DiagnosticStatusWrapper& status);
  void tick(const ros::TimerEvent&) { updater_.update(); }

  std::string input_;
  double min_rate_hz_ = 4.0, max_rate_hz_ = 35.0, max_delay_s_ = 5.0;
  diagnostic_updater::Updater updater_;
  std::unique_ptr<diagnostic_updater::FrequencyStatus> frequency_;
  std::unique_ptr<diagnostic_updater::TimeStampStatus> stamps_;
  ros::Timer timer_;
  std::mutex mutex_;
  std::size_t processed_ = 0, rejected_ = 0;
  std::string last_rejection_;
  std::map<std::string, double> logged_;  ///< kind of reason -> wall s when last logged
  ros::Time last_rejection_time_, last_processed_time_;
};

}  // namespace satloc
