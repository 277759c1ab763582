#include "satloc/pf/lost_monitor.h"

#include <cmath>

namespace satloc::pf {

LostMonitor::Event LostMonitor::update(double stamp, double ll, double cloud_sigma_m, bool tracking) {
  if (!std::isfinite(ll)) ll = -1e3;  // no particle explains the frame at all
  if (!started_ || !tracking) {
    respread_ = lost_;
    slow_ = fast_ = ll;
    started_ = true;
    good_frames_ = 0;
    return Event::kNone;
  }
  fast_ += params_.fast_rate * (ll - fast_);
  if (!lost_) {
    if (params_.lost_drop > 0.0 && fast_ < slow_ - params_.lost_drop) {
      lost_ = true;
      lost_since_ = stamp;
      lost_slow_ = slow_;
      respread_ = false;
      good_frames_ = 0;
      return Event::kLost;
    }
    slow_ += params_.slow_rate * (ll - slow_);
    return Event::kNone;
  }
  // A tight cloud alone proves nothing: the cloud that lost the car stays tight. It must have
  // been spread again (global localization) or explain the frames as well as before the loss.
  const bool explains = respread_ || fast_ >= lost_slow_ - 0.5 * params_.lost_drop;
  good_frames_ = cloud_sigma_m < params_.converged_sigma_m && explains ? good_frames_ + 1 : 0;
  if (good_frames_ < params_.converged_frames) return Event::kNone;
  lost_ = false;
  slow_ = fast_;  // the new place's likelihood is the new baseline
  return Event::kReconverged;
}

}  // namespace satloc::pf
