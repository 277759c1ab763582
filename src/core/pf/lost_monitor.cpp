#include "satloc/pf/lost_monitor.h"

#include <cmath>

namespace satloc::pf {

LostMonitor::Event LostMonitor::update(double stamp, double ll, double cloud_sigma_m, bool tracking,
                                       int recovery_particles) {
  if (!std::isfinite(ll)) ll = -1e3;  // no particle explains the frame at all
  if (!started_ || !tracking) {
    respread_ = lost_;
    slow_ = fast_ = ll;
    started_ = true;
    good_frames_ = 0;
    armed_ = false;
    armed_frames_ = 0;
    return Event::kNone;
  }
  if (!lost_ && !armed_) {
    // Until the cloud has first converged (after a start or a global phase) its likelihood
    // changes as it finds its place (demo, a known start 5 m wide: 56 nats down in the second
    // frame, then lost for the whole drive): the averages start from the converged cloud.
    slow_ = fast_ = ll;
    armed_frames_ = cloud_sigma_m < params_.converged_sigma_m ? armed_frames_ + 1 : 0;
    armed_ = armed_frames_ >= params_.converged_frames;
    return Event::kNone;
  }
  fast_ += params_.fast_rate * (ll - fast_);
  if (lost_ && recovery_particles > 0) respread_ = true;
  if (!lost_) {
    if (params_.lost_drop > 0.0 && fast_ < slow_ - params_.lost_drop) {
      lost_ = true;
      lost_since_ = stamp;
      respread_ = false;
      good_frames_ = 0;
      return Event::kLost;
    }
    slow_ += params_.slow_rate * (ll - slow_);
    return Event::kNone;
  }
  // A tight cloud alone proves nothing: the cloud that lost the car stays tight (kidnapped demo,
  // defaults: tight and 250 m off, its likelihood back within 2.5 nats of the old level at
  // times). Only a cloud that was spread again (global localization, recovery particles) counts.
  good_frames_ = cloud_sigma_m < params_.converged_sigma_m && respread_ ? good_frames_ + 1 : 0;
  if (good_frames_ < params_.converged_frames) return Event::kNone;
  lost_ = false;
  slow_ = fast_;  // the new place's likelihood is the new baseline
  return Event::kReconverged;
}

}  // namespace satloc::pf
