#include "satloc/stereo/ground_reach.h"

#include <cmath>

#include "satloc/stereo/mr_sgbm.h"

namespace satloc::stereo {

GroundReach groundReach(const StereoModel& model, const CameraMount& mount, double lowest_row, int max_disparity) {
  if (!(model.fx > 0.0 && model.fy > 0.0 && model.baseline > 0.0)) {
    throw StereoError("groundReach: the stereo model needs fx, fy and a baseline > 0");
  }
  if (!(mount.height_m > 0.0)) throw StereoError("groundReach: the camera must be above the ground (height > 0)");
  if (max_disparity < 1) throw StereoError("groundReach: max_disparity must be >= 1 px");
  GroundReach reach;
  const double fb = model.fx * model.baseline;
  reach.nearest_matched_m = fb / max_disparity;
  // The ray through the row, (., (v - cy) / fy, 1) in the optical frame (y down), against the
  // world's down direction there, (0, cos p, sin p): the ground lies height / (ray . down) along it.
  const double down = (lowest_row - model.cy) / model.fy * std::cos(mount.pitch_down_rad) +
                      std::sin(mount.pitch_down_rad);
  if (down > 0.0) {
    reach.nearest_ground_m = mount.height_m / down;
    reach.disparities_needed = 16 * static_cast<int>(std::ceil(fb / reach.nearest_ground_m / 16.0));
  }
  return reach;
}

}  // namespace satloc::stereo
