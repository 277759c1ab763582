#include "satloc/pf/ancestry.h"

#include <algorithm>
#include <stdexcept>

namespace satloc::pf {

void Ancestry::addFrame(double stamp, const Particles& particles, const std::vector<int32_t>& parents) {
  if (parents.size() != particles.size()) throw std::invalid_argument("Ancestry::addFrame: one parent per particle");
  Frame f;
  f.stamp = stamp;
  f.x.assign(particles.x.begin(), particles.x.end());
  f.y.assign(particles.y.begin(), particles.y.end());
  f.theta.assign(particles.theta.begin(), particles.theta.end());
  f.parent = parents;
  frames_.push_back(std::move(f));
}

std::vector<std::pair<double, Pose2>> Ancestry::backtrack(std::size_t index) const {
  std::vector<std::pair<double, Pose2>> path;
  if (frames_.empty() || index >= frames_.back().parent.size()) return path;
  int64_t i = static_cast<int64_t>(index);
  for (std::size_t f = frames_.size(); f-- > 0 && i >= 0;) {
    const Frame& fr = frames_[f];
    path.push_back({fr.stamp, Pose2{fr.x[i], fr.y[i], fr.theta[i]}});
    i = fr.parent[i];
  }
  std::reverse(path.begin(), path.end());
  return path;
}

namespace {

// Keeps only entries `keep` (sorted, unique) of a frame, in order.
template <typename Frame>
void compact(Frame* frame, const std::vector<int32_t>& keep) {
  Frame out;
  out.stamp = frame->stamp;
  for (int32_t i : keep) {
    out.x.push_back(frame->x[i]);
    out.y.push_back(frame->y[i]);
    out.theta.push_back(frame->theta[i]);
    out.parent.push_back(frame->parent[i]);
  }
  *frame = std::move(out);
}

}  // namespace

void Ancestry::prune() {
  if (frames_.empty()) return;
  // Walk back from the last frame (kept whole, so its indices stay valid for the next
  // frame): in each older frame keep only the parents of kept particles, and renumber the
  // parent indices into the compacted frame.
  std::vector<int32_t> keep(frames_.back().parent.size());
  for (std::size_t i = 0; i < keep.size(); ++i) keep[i] = static_cast<int32_t>(i);
  for (std::size_t f = frames_.size(); f-- > 1;) {
    Frame& child = frames_[f];
    std::vector<int32_t> needed;
    for (int32_t i : keep) {
      if (child.parent[i] >= 0) needed.push_back(child.parent[i]);
    }
    std::sort(needed.begin(), needed.end());
    needed.erase(std::unique(needed.begin(), needed.end()), needed.end());
    compact(&child, keep);
    for (int32_t& p : child.parent) {
      if (p >= 0) p = static_cast<int32_t>(std::lower_bound(needed.begin(), needed.end(), p) - needed.begin());
    }
    keep = std::move(needed);
  }
  compact(&frames_.front(), keep);
}

std::size_t Ancestry::bytes() const {
  std::size_t n = 0;
  for (const Frame& f : frames_) n += f.parent.size() * (3 * sizeof(float) + sizeof(int32_t));
  return n;
}

}  // namespace satloc::pf
