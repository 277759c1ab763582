#include <ros/ros.h>

#include <exception>

#include "satloc/ros/pf_localizer.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "pf_localizer");
  // Held outside the try block: destroying the last NodeHandle shuts rosconsole down,
  // and the error below must still be printed.
  ros::NodeHandle nh, pnh("~");
  try {
    satloc::PfLocalizer localizer(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("pf_localizer: %s", e.what());
    return 1;
  }
  return 0;
}
