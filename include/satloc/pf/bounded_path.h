#pragma once
/// @file
/// A trajectory kept within a number of poses for display (pf/path): hours of driving at 10-20 Hz
/// would otherwise grow it without bound, and it is published whole.

#include <cstddef>
#include <utility>
#include <vector>

namespace satloc::pf {

/// The poses of a drive decimated evenly to at most `max_poses` (0: no bound): every `stride`-th
/// pose since the start is kept, and the stride doubles (every second kept pose goes) whenever
/// the bound would be passed; the newest pose is always the last, kept or not. So the whole
/// drive stays drawn at one even spacing, between half the bound and the bound.
template <class Pose>
class BoundedPath {
 public:
  explicit BoundedPath(std::size_t max_poses = 0) : max_poses_(max_poses) {}

  void append(Pose pose) {
    if (provisional_) poses_.pop_back();
    provisional_ = count_ % stride_ != 0;
    ++count_;
    poses_.push_back(std::move(pose));
    if (max_poses_ == 0 || poses_.size() <= max_poses_) return;
    // Keep the kept poses at multiples of 2 stride (even positions among them), and the newest.
    Pose newest = std::move(poses_.back());
    poses_.pop_back();
    std::size_t kept = 0;
    for (std::size_t i = 0; i < poses_.size(); i += 2) poses_[kept++] = std::move(poses_[i]);
    poses_.resize(kept);
    stride_ *= 2;
    provisional_ = (count_ - 1) % stride_ != 0;
    poses_.push_back(std::move(newest));
  }

  /// The newest pose estimated again (the same stamp): it takes the last one's place.
  void replaceLast(Pose pose) {
    if (poses_.empty()) {
      append(std::move(pose));
    } else {
      poses_.back() = std::move(pose);
    }
  }

  void clear() {
    poses_.clear();
    count_ = 0;
    stride_ = 1;
    provisional_ = false;
  }

  const std::vector<Pose>& poses() const { return poses_; }
  std::size_t stride() const { return stride_; }  ///< every how many poses of the drive one is kept

 private:
  std::size_t max_poses_;
  std::vector<Pose> poses_;
  std::size_t count_ = 0;   ///< poses appended since the start
  std::size_t stride_ = 1;
  bool provisional_ = false;  ///< the last pose is the newest only, not on the stride
};

}  // namespace satloc::pf
