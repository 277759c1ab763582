#include <ros/ros.h>

#include <exception>

#include "satloc/ros/map_server.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "map_server");
  try {
    satloc::MapServer server(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("map_server: %s", e.what());
    return 1;
  }
  return 0;
}
