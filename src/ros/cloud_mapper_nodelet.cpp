// The nodelet satloc/cloud_mapper: the same CloudMapper class as the cloud_mapper node, in a nodelet
// manager: the merged cloud and the overlay; stereo_depth's clouds arrive without serialization.
#include <pluginlib/class_list_macros.hpp>

#include "satloc/ros/cloud_mapper.h"
#include "satloc/ros/nodelet.h"

namespace satloc {
constexpr char kCloudMapperName[] = "cloud_mapper";
using CloudMapperNodelet = NodeletOf<CloudMapper, kCloudMapperName>;
}  // namespace satloc

PLUGINLIB_EXPORT_CLASS(satloc::CloudMapperNodelet, nodelet::Nodelet)
