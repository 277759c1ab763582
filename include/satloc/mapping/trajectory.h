#pragma once
/// @file
/// A timed trajectory read from a TUM file ("t x y z qx qy qz qw", DESIGN §4), with poses
/// interpolated between its rows (linear position, slerp rotation).

#include <Eigen/Geometry>

#include <optional>
#include <string>
#include <vector>

namespace satloc::mapping {

class Trajectory {
 public:
  /// Reads a TUM file; rows must have 8 numbers and increasing stamps, '#' lines are
  /// comments. Throws MappingError naming the file and line.
  static Trajectory readTum(const std::string& path);

  void add(double stamp, const Eigen::Isometry3d& pose);
  /// The pose at `stamp`, interpolated; nullopt outside [first stamp - tolerance,
  /// last stamp + tolerance] or across a gap longer than max_gap_s.
  std::optional<Eigen::Isometry3d> at(double stamp, double tolerance_s = 0.05, double max_gap_s = 1.0) const;
  size_t size() const { return stamps_.size(); }
  bool empty() const { return stamps_.empty(); }

 private:
  std::vector<double> stamps_;
  std::vector<Eigen::Isometry3d, Eigen::aligned_allocator<Eigen::Isometry3d>> poses_;
};

}  // namespace satloc::mapping
