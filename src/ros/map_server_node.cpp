#include <ros/ros.h>

#include <exception>

#include "satloc/ros/map_server.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "map_server");
  // Held outside the try block: destroying the last NodeHandle shuts rosconsole down,
  // and the error below must still be printed.
  ros::NodeHandle nh, pnh("~");
  try {
    satloc::MapServer server(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("map_server: %s", e.what());
    return 1;
  }
  return 0;
}
