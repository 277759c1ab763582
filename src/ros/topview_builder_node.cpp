#include <ros/ros.h>

#include <exception>

#include "satloc/ros/topview_builder.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "topview_builder");
  // Held outside the try block: destroying the last NodeHandle shuts rosconsole down,
  // and the error below must still be printed.
  ros::NodeHandle nh, pnh("~");
  try {
    satloc::TopviewBuilder builder(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("topview_builder: %s", e.what());
    return 1;
  }
  return 0;
}
