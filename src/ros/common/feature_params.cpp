#include "satloc/ros/feature_params.h"

#include <stdexcept>
#include <string>

namespace satloc {

void readFeatureParams(const ros::NodeHandle& nh, maps::FeatureParams* f) {
  using Mode = maps::FeatureParams::Mode;
  const std::string ns = nh.resolveName("features");
  std::string mode = f->mode == Mode::kGlobal ? "global" : "tophat";
  nh.param("features/mode", mode, mode);
  if (mode != "global" && mode != "tophat") {
    throw std::runtime_error("parameter " + ns + "/mode must be 'global' or 'tophat', not '" + mode + "'");
  }
  f->mode = mode == "global" ? Mode::kGlobal : Mode::kTopHat;
  nh.param("features/global_threshold", f->global_threshold, f->global_threshold);
  nh.param("features/tophat_radius_m", f->tophat_radius_m, f->tophat_radius_m);
  nh.param("features/tophat_threshold", f->tophat_threshold, f->tophat_threshold);
  nh.param("features/dark_features", f->dark_features, f->dark_features);
  nh.param("features/region_margin_m", f->region_margin_m, f->region_margin_m);
  nh.param("features/min_area_m2", f->min_area_m2, f->min_area_m2);
  if (f->tophat_radius_m <= 0.0) throw std::runtime_error("parameter " + ns + "/tophat_radius_m must be > 0 (metres)");
  if (f->region_margin_m < 0.0) throw std::runtime_error("parameter " + ns + "/region_margin_m must be >= 0 (metres)");
  if (f->min_area_m2 < 0.0) throw std::runtime_error("parameter " + ns + "/min_area_m2 must be >= 0 (m^2)");
}

}  // namespace satloc
