#include "satloc/ros/input_diagnostics.h"

#include <cctype>
#include <stdexcept>

namespace satloc {
namespace {

/// A refusal keeps the status at WARN this long (s of ROS time) after it.
constexpr double kRejectionMemoryS = 5.0;
constexpr double kLogPeriodS = 5.0;      ///< each kind of refusal is logged at most this often (wall s)
constexpr std::size_t kMaxKinds = 64;    ///< kinds remembered for that (more: start over)

}  // namespace

InputDiagnostics::InputDiagnostics(ros::NodeHandle nh, ros::NodeHandle pnh, const std::string& input)
    : input_(input), updater_(nh, pnh, pnh.getNamespace()) {
  pnh.param("diagnostic_min_rate", min_rate_hz_, min_rate_hz_);
  pnh.param("diagnostic_max_rate", max_rate_hz_, max_rate_hz_);
  pnh.param("diagnostic_max_delay", max_delay_s_, max_delay_s_);
  if (!(min_rate_hz_ >= 0.0 && max_rate_hz_ > min_rate_hz_)) {
    throw std::runtime_error(
        "parameters ~diagnostic_min_rate and ~diagnostic_max_rate must satisfy 0 <= min < max (Hz)");
  }
  if (!(max_delay_s_ > 0.0)) throw std::runtime_error("parameter ~diagnostic_max_delay must be > 0 (s)");
  updater_.setHardwareID("satloc");  // as pf_localizer's status: the camera's own driver names the hardware
  // The rate over the last 5 updates (5 s): a drive's first seconds are judged within 5 s.
  frequency_ = std::make_unique<diagnostic_updater::FrequencyStatus>(
      diagnostic_updater::FrequencyStatusParam(&min_rate_hz_, &max_rate_hz_, 0.1, 5), input_ + " rate");
  stamps_ = std::make_unique<diagnostic_updater::TimeStampStatus>(
      diagnostic_updater::TimeStampStatusParam(-1.0, max_delay_s_), input_ + " stamps");
  updater_.add(*frequency_);
  updater_.add(*stamps_);
  updater_.add("processing", this, &InputDiagnostics::report);
  timer_ = nh.createTimer(ros::Duration(1.0), &InputDiagnostics::tick, this);
}

void InputDiagnostics::received(const ros::Time& stamp) {
  frequency_->tick();
  stamps_->tick(stamp);
}

void InputDiagnostics::processed() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++processed_;
  last_processed_time_ = ros::Time::now();
}

bool InputDiagnostics::rejected(const std::string& why) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++rejected_;
  last_rejection_ = why;
  last_rejection_time_ = ros::Time::now();
  std::string kind;
  for (const char c : why) {
    if (!std::isdigit(static_cast<unsigned char>(c)) && c != '.' && c != '-' && c != '+') kind += c;
  }
  if (logged_.size() > kMaxKinds) logged_.clear();
  const double now = ros::WallTime::now().toSec();
  const auto it = logged_.find(kind);
  if (it != logged_.end() && now - it->second < kLogPeriodS) return false;
  logged_[kind] = now;
  return true;
}

void InputDiagnostics::report(diagnostic_updater::DiagnosticStatusWrapper& status) {
  std::lock_guard<std::mutex> lock(mutex_);
  const ros::Time now = ros::Time::now();
  const auto within = [&](const ros::Time& t) { return !t.isZero() && (now - t).toSec() < kRejectionMemoryS; };
  const bool recent = within(last_rejection_time_);
  if (recent && !within(last_processed_time_)) {
    status.summary(diagnostic_msgs::DiagnosticStatus::ERROR, "every recent input refused: " + last_rejection_);
  } else if (recent) {
    status.summary(diagnostic_msgs::DiagnosticStatus::WARN, "inputs refused: " + last_rejection_);
  } else {
    status.summary(diagnostic_msgs::DiagnosticStatus::OK, processed_ > 0 ? "ok" : "no input yet");
  }
  status.add("input", input_);
  status.add("processed", processed_);
  status.add("rejected", rejected_);
  status.add("last rejection", last_rejection_.empty() ? "none" : last_rejection_);
}

}  // namespace satloc
