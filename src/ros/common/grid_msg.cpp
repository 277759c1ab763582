#include "satloc/ros/grid_msg.h"

#include "satloc/maps/occupancy.h"

namespace satloc {

nav_msgs::OccupancyGridPtr toGridMsg(const cv::Mat& layer, const geo::GridGeometry& grid,
                                     double resolution, const std_msgs::Header& header) {
  nav_msgs::OccupancyGridPtr msg(new nav_msgs::OccupancyGrid);
  msg->header = header;
  msg->info.map_load_time = header.stamp;
  msg->info.resolution = static_cast<float>(resolution);
  msg->info.width = static_cast<uint32_t>(layer.cols);
  msg->info.height = static_cast<uint32_t>(layer.rows);
  msg->info.origin.position.x = grid.origin.x();
  msg->info.origin.position.y = grid.origin.y();
  msg->info.origin.orientation.w = 1.0;
  msg->data = maps::toOccupancyData(layer);
  return msg;
}

}  // namespace satloc
