#pragma once
/// @file
/// Whether the observations contradict the online estimate (issue 13, part 3). A filter locked
/// onto a wrong place keeps a tight cloud and nearly the likelihood it had when right (a
/// self-similar road), so neither its spread nor a fall of its likelihood shows it (demo, known
/// start: 4-12 m off for two minutes, and pf/info said nothing). That the map explains the view
/// better elsewhere does show it: FitCheck scores each frame's observation (the filter's own
/// road and chamfer factors) at a grid of offsets (east, north) around the estimate, and keeps
/// for each offset a fading sum of its log likelihood ratio against the estimate. A wrong lock
/// follows VO from a wrong start, so it stays displaced from the truth by the same map-frame
/// offset (a dead-reckoned track differs from the truth by a constant transform; a heading
/// error makes it drift slowly), also through turns, where an offset in the estimate's own frame
/// would turn with it. The sum at the true offset grows frame after frame while the others'
/// noise averages out (demo: the truth 3-6 nats a frame above the estimate, about 200 nats over
/// 50 frames). Once the best sum beyond min_offset_m exceeds contradiction_nats, the estimate is
/// contradicted.

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "satloc/pf/motion.h"

namespace satloc::pf {

struct FitCheckParams {
  bool enabled = false;   ///< off: no probes, never contradicted
  double radius_m = 12.0;  ///< probes within this of the estimate (east, north)
  double step_m = 1.0;     ///< spacing of the probes
  /// The sums fade by 1 - 1 / memory_frames a frame: about this many frames make a verdict.
  double memory_frames = 50.0;
  /// Contradicted when an offset's sum exceeds the estimate's by this (nats).
  double contradiction_nats = 60.0;
  /// The protection region: the probes whose sum lies within region_nats of the best of them
  /// and the estimate's (0) are places the observations cannot tell from the best, and radius95
  /// reaches the farthest of them (radius99 with region_nats times chi2_2(0.99) / chi2_2(0.95)).
  /// 0: no region (the radii come from the cloud alone).
  double region_nats = 0.0;
  /// Top-view points a probe scores (an even subsample of the filter's own; 0: all of those).
  /// The probes cost points x probes lookups a frame.
  int points = 0;
  /// Offsets nearer than this are the estimate itself (the cloud's own width): never a verdict.
  double min_offset_m = 3.0;
};

/// @throws std::invalid_argument naming the first parameter out of its range.
void validate(const FitCheckParams& params);

/// `pose` moved by `offset` (east, north; m), with its heading.
inline Pose2 shifted(const Pose2& pose, const Eigen::Vector2d& offset) {
  return {pose.x + offset.x(), pose.y + offset.y(), pose.theta};
}

class FitCheck {
 public:
  /// The frame's observation log likelihood of a pose.
  using Score = std::function<double(const Pose2&)>;

  /// @throws as validate().
  explicit FitCheck(const FitCheckParams& params = {});
  const FitCheckParams& params() const { return params_; }
  /// Forgets the sums: after a (re)initialization, a step VO did not see or a recovery, the
  /// estimate's offset to the truth is not the one summed.
  void reset();
  /// One frame: scores the estimate and every probe and adds each probe's ratio to its sum.
  /// A non-finite score counts as the probe being no better than the estimate.
  void update(const Pose2& estimate, const Score& score);

  /// Frames summed since the last reset.
  int frames() const { return frames_; }
  /// The largest sum beyond min_offset_m, over the estimate's (nats; 0 before any frame).
  double advantage() const { return advantage_; }
  /// Its offset (east, north; m).
  const Eigen::Vector2d& bestOffset() const { return best_offset_; }
  /// How unambiguous the best offset is: its sum less the best sum of the offsets more than
  /// min_offset_m away from it (nats; a repeating road gives two near-equal places, and then a
  /// recovery would be a guess).
  double margin() const { return margin_; }
  bool contradicted() const { return params_.enabled && advantage_ >= params_.contradiction_nats; }
  /// The distance to the farthest probe whose sum is within `delta` nats of the best of all
  /// probes' (the near ones too) and the estimate's (0): 0 when the estimate beats every probe
  /// by more than delta.
  double regionRadius(double delta) const;
  /// How far a protection radius must reach to hold the better offset, by how sure it is:
  /// |bestOffset| times advantage / contradiction_nats, at most |bestOffset| (m; 0 if none).
  double doubtRadius() const;

 private:
  FitCheckParams params_;
  std::vector<Eigen::Vector2d> offsets_;  ///< probes (east, north); those within min_offset_m only for the region
  std::vector<double> sums_;              ///< per probe: the fading sum of its ratio (nats)
  int frames_ = 0;
  double advantage_ = 0.0;
  double margin_ = 0.0;
  Eigen::Vector2d best_offset_ = Eigen::Vector2d::Zero();
};

}  // namespace satloc::pf
