#include <ros/ros.h>

#include <exception>

#include "satloc/ros/cloud_mapper.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "cloud_mapper");
  // Held outside the try block: destroying the last NodeHandle shuts rosconsole down,
  // and the error below must still be printed.
  ros::NodeHandle nh, pnh("~");
  try {
    satloc::CloudMapper mapper(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("cloud_mapper: %s", e.what());
    return 1;
  }
  return 0;
}
