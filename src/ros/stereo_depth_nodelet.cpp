// The nodelet satloc/stereo_depth: the same StereoDepth class as the stereo_depth node, in a nodelet
// manager: MR-SGBM disparity and the coloured point cloud; rectified images from stereo_image_proc arrive without a copy.
#include <pluginlib/class_list_macros.hpp>

#include "satloc/ros/stereo_depth.h"
#include "satloc/ros/nodelet.h"

namespace satloc {
constexpr char kStereoDepthName[] = "stereo_depth";
using StereoDepthNodelet = NodeletOf<StereoDepth, kStereoDepthName>;
}  // namespace satloc

PLUGINLIB_EXPORT_CLASS(satloc::StereoDepthNodelet, nodelet::Nodelet)
