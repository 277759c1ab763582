#pragma once
/// @file
/// An encoded layer (int8 OccupancyGrid values, image row 0 = top/north) as a
/// nav_msgs/OccupancyGrid: the one conversion that map_server and topview_builder share.

#include <nav_msgs/OccupancyGrid.h>
#include <opencv2/core.hpp>
#include <std_msgs/Header.h>

#include "satloc/geo/grid_geometry.h"

namespace satloc {

/// Rows are flipped (grid row 0 at the origin); `resolution` (m/px) may differ from
/// `grid.resolution` for a downsampled preview of the same area.
nav_msgs::OccupancyGridPtr toGridMsg(const cv::Mat& layer, const geo::GridGeometry& grid,
                                     double resolution, const std_msgs::Header& header);

}  // namespace satloc
