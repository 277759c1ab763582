#pragma once
/// @file
/// The ancestry of the particles (DESIGN §6, offline estimate): per frame, each particle's
/// state and the index of its parent in the previous frame. Lineages that die out are
/// pruned, so after coalescence only the surviving trunk is kept.

#include <cstdint>
#include <vector>

#include "satloc/pf/motion.h"

namespace satloc::pf {

/// A compact store of per-frame particle states (float x, y, theta) and parent indices.
class Ancestry {
 public:
  /// Appends a frame: its time stamp (s), the states and each particle's parent index in the
  /// previous frame (-1: no parent, e.g. an initial or recovery particle).
  void addFrame(double stamp, const Particles& particles, const std::vector<int32_t>& parents);

  /// The lineage of particle `index` of the last frame, from the oldest ancestor to it:
  /// (stamp, pose) pairs; it starts later than frame 0 if the lineage began with a -1 parent.
  std::vector<std::pair<double, Pose2>> backtrack(std::size_t index) const;

  /// Drops every stored particle with no descendant in the last frame and renumbers the
  /// parents. Frames stay (with possibly few particles).
  void prune();

  std::size_t frames() const { return frames_.size(); }
  /// Particles stored in frame f (after pruning, only ancestors of the last frame).
  std::size_t particlesIn(std::size_t f) const { return frames_[f].parent.size(); }
  /// Bytes held by the states and parents.
  std::size_t bytes() const;
  void clear() { frames_.clear(); }

 private:
  struct Frame {
    double stamp;
    std::vector<float> x, y, theta;
    std::vector<int32_t> parent;
  };
  std::vector<Frame> frames_;
};

}  // namespace satloc::pf
