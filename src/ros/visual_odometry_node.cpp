#include <ros/ros.h>

#include <exception>

#include "satloc/ros/visual_odometry.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "visual_odometry");
  // Held outside the try block: destroying the last NodeHandle shuts rosconsole down,
  // and the error below must still be printed.
  ros::NodeHandle nh, pnh("~");
  try {
    satloc::VisualOdometry node(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("visual_odometry: %s", e.what());
    return 1;
  }
  return 0;
}
