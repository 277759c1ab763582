#pragma once
/// @file
/// Whether a rig's disparity range reaches the nearest ground it sees: the depth of the ground
/// at the lowest matched row, against the depth that the largest disparity stands for. A rig
/// with a long focal length and a wide baseline (KITTI's fx B is four times the BumbleBee2's)
/// needs more disparities to see the road just ahead of the car.

#include "satloc/stereo/point_cloud.h"

namespace satloc::stereo {

/// The camera over flat ground: its height and how far its optical axis points down.
struct CameraMount {
  double height_m = 0.0;        ///< optical centre above the ground (m), > 0
  double pitch_down_rad = 0.0;  ///< the optical axis below the horizontal (rad; up is negative)
};

struct GroundReach {
  double nearest_ground_m = 0.0;   ///< depth Z of the ground at the lowest matched row (m); 0: no ground seen there
  double nearest_matched_m = 0.0;  ///< the nearest depth the disparity range can match: fx B / max_disparity (m)
  int disparities_needed = 0;      ///< the least multiple of 16 that reaches nearest_ground_m
  bool reaches() const { return nearest_ground_m <= 0.0 || nearest_matched_m <= nearest_ground_m; }
};

/// The ground's depth at image row `lowest_row` (the ROI's bottom) for a camera at `mount`, and
/// the disparity range `max_disparity` (px) against it. @throws StereoError on a model without a
/// focal length or baseline, a mount without height, or max_disparity < 1.
GroundReach groundReach(const StereoModel& model, const CameraMount& mount, double lowest_row, int max_disparity);

}  // namespace satloc::stereo
