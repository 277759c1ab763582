#pragma once
/// @file
/// sensor_msgs/PointCloud2 <-> the core's stereo::PointCloud, for the nodes that take or
/// give clouds (topview_builder, cloud_mapper).

#include <sensor_msgs/PointCloud2.h>

#include "satloc/stereo/point_cloud.h"

namespace satloc {

/// The cloud's points and colours (white without an rgb field, PCL's 0x00RRGGBB packing),
/// row by row (rows may be padded: row_step >= width * point_step).
/// @throws std::runtime_error on a cloud without float32 x, y, z, with a field outside
///         point_step, big-endian, or with sizes that disagree with its data.
stereo::PointCloud fromPointCloud2(const sensor_msgs::PointCloud2& msg);

}  // namespace satloc
