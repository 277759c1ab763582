#pragma once
/// @file
/// Whether the filter considers itself lost (kidnapped) or re-converged. A kidnap shows as a
/// sudden fall of the frame likelihood (the log of the weighted mean likelihood, FrameStats::
/// log_mean_likelihood): the fast average of its log falls far below the slow one. Once lost,
/// it is re-converged when the whole cloud, spread again since (a global re-localization or
/// recovery particles), has stayed tight for a while. A tight cloud alone proves nothing: the
/// one that lost the car stays tight, so without lost_relocalize or recovery the filter stays
/// lost until an initialpose or global_localization. A filter that locked onto a wrong place sees
/// nearly the likelihood of the right one on a self-similar road (demo, kidnapped: -5 to -9
/// against -2 to -6 before the jump), so only the fall itself is a usable signal (-14 to -31
/// in the first second after the jump).

namespace satloc::pf {

struct LostParams {
  double slow_rate = 0.01;  ///< per frame: slow average of the log likelihood (about 10 s at 10 Hz)
  double fast_rate = 0.3;   ///< per frame: fast average (about 0.3 s)
  /// Lost when the fast average falls below the slow one by more than this (nats; <= 0: never).
  double lost_drop = 5.0;
  /// Re-converged once the whole cloud's position std dev has stayed below converged_sigma_m
  /// for converged_frames frames in a row of tracking (outside the global phase), once it has
  /// been spread again (see the file comment).
  double converged_sigma_m = 2.0;
  int converged_frames = 10;
};

class LostMonitor {
 public:
  enum class Event { kNone, kLost, kReconverged };

  explicit LostMonitor(const LostParams& params = {}) : params_(params) {}
  /// One finished frame: its log mean likelihood, the whole cloud's position std dev (m), and
  /// whether the filter is tracking (false during global localization: the averages restart).
  /// `recovery_particles`: injected by augmented MCL in this frame (they spread the cloud too).
  Event update(double stamp, double log_likelihood, double cloud_sigma_m, bool tracking, int recovery_particles = 0);
  bool lost() const { return lost_; }
  /// Stamp of the frame that made it lost (valid while lost, and after kReconverged).
  double lostSince() const { return lost_since_; }
  /// Fast minus slow average (nats): how far the likelihood has fallen.
  double drop() const { return slow_ - fast_; }
  void reset() {
    lost_ = false;
    started_ = false;
    armed_ = false;
    good_frames_ = armed_frames_ = 0;
  }
  /// False until the cloud has first converged (converged_frames tight frames) after a start or
  /// a global phase: before, the likelihood moves as the cloud finds its place, and no fall of
  /// it counts.
  bool armed() const { return armed_; }

 private:
  LostParams params_;
  bool lost_ = false, started_ = false;
  bool respread_ = false;  ///< a global phase or recovery particles came since the loss
  bool armed_ = false;     ///< the cloud has converged since the start: falls of the likelihood count
  int armed_frames_ = 0;   ///< tight frames in a row before armed_
  double slow_ = 0.0, fast_ = 0.0, lost_since_ = 0.0;
  int good_frames_ = 0;
};

}  // namespace satloc::pf
