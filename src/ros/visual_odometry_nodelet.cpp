// The nodelet satloc/visual_odometry: the same VisualOdometry class as the visual_odometry node, in a nodelet
// manager: the stereo VO; the rectified images arrive without a copy.
#include <pluginlib/class_list_macros.hpp>

#include "satloc/ros/visual_odometry.h"
#include "satloc/ros/nodelet.h"

namespace satloc {
constexpr char kVisualOdometryName[] = "visual_odometry";
using VisualOdometryNodelet = NodeletOf<VisualOdometry, kVisualOdometryName>;
}  // namespace satloc

PLUGINLIB_EXPORT_CLASS(satloc::VisualOdometryNodelet, nodelet::Nodelet)
