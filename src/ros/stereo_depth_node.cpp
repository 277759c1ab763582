#include <ros/ros.h>

#include <exception>

#include "satloc/ros/stereo_depth.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "stereo_depth");
  try {
    satloc::StereoDepth node(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("stereo_depth: %s", e.what());
    return 1;
  }
  return 0;
}
