#pragma once
/// @file
/// Thinning of a frame cloud before it is merged and pasted. In a stereo cloud consecutive
/// points are neighbouring pixels of a row, and near the camera a 5 cm cell holds dozens of
/// them (the BumbleBee2's pixel is 6 mm wide at 5 m): placing each one costs a transform, a
/// cell lookup and a running-mean step, for a cell that the first of them already found.
/// Here a run of consecutive points within `spacing` (3D, in the cloud's frame) of the run's
/// first point becomes one point, at the run's mean position and colour, weighted by its
/// length. The mean is exact (the map <- cloud pose is affine); what changes is that all the
/// run's points count in the cell of their mean, at most `spacing` away from each of them.

#include <cstdint>
#include <vector>

#include "satloc/stereo/point_cloud.h"

namespace satloc::mapping {

/// A thinned cloud: one point per run of neighbours, the run's length and its first point.
struct ThinnedCloud {
  stereo::PointCloud cloud;    ///< mean position and colour of each run (cloud frame)
  std::vector<uint32_t> weight;  ///< points of each run (>= 1); they sum to the input's size
  std::vector<uint32_t> first;   ///< index in the input of each run's first point (for labels)
  /// The input's point count.
  size_t input_points = 0;
};

/// Thins `cloud` (see the file comment). spacing 0 keeps every point (weight 1). A non-finite
/// point is passed on alone (weight 1), so that the merge still counts it as invalid.
/// Throws MappingError on a negative or non-finite spacing or mismatched colours.
ThinnedCloud thinCloud(const stereo::PointCloud& cloud, double spacing);
/// The same into `out`, whose buffers are reused (a node thins one cloud per frame).
void thinCloud(const stereo::PointCloud& cloud, double spacing, ThinnedCloud* out);

/// `values` (one per input point, e.g. labels) taken at each run's first point.
template <typename T>
std::vector<T> atRunStarts(const ThinnedCloud& thinned, const std::vector<T>& values) {
  std::vector<T> out(thinned.first.size());
  for (size_t i = 0; i < out.size(); ++i) out[i] = values[thinned.first[i]];
  return out;
}

}  // namespace satloc::mapping
