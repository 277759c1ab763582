<?xml version="1.0"?>
<package format="3">
  <name>satloc</name>
  <version>0.1.0</version>
  <description>
    Global vehicle localization without GPS: stereo visual odometry, stereo top views,
    satellite images and road maps fused in a particle filter (Senlet and Elgammal,
    ICCV Workshops 2011). Also builds a 3D point cloud of the road and a
    high-resolution road overlay on the satellite map.
  </description>
  <maintainer email="satloc@example.org">satloc developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <!-- ROS layer -->
  <depend>roscpp</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>          <!-- the nodelets' PLUGINLIB_EXPORT_CLASS -->
  <depend>rospy</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>stereo_msgs</depend>
  <depend>cv_bridge</depend>
  <depend>image_transport</depend>
  <depend>message_filters</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_eigen</depend>
  <depend>tf2_geometry_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>diagnostic_updater</depend>
  <depend>rosbag</depend>
  <depend>dynamic_reconfigure</depend>
  <depend>tf2_msgs</depend>

  <!-- ROS-free core -->
  <depend>libopencv-dev</depend>
  <depend>eigen</depend>
  <depend>yaml-cpp</depend>
  <depend>libgdal-dev</depend>
  <depend>libpng-dev</depend>
  <depend>geographiclib</depend>

  <!-- the simulator's Python binding (satloc._sim) -->
  <build_depend>pybind11-dev</build_depend>

  <!-- Python tools -->
  <exec_depend>roslaunch</exec_depend>      <!-- localize and the fault suite start the chain with it -->
  <exec_depend>rosgraph</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>  <!-- the player's /clock -->
  <exec_depend>python3-osmium</exec_depend> <!-- pyosmium: OSM road networks (maps, simulate) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-gdal</exec_depend>
  <exec_depend>python3-distributed</exec_depend>  <!-- the world sweep (make bench BENCH=worlds) -->
  <!-- launch files: rviz, and image_proc's nodelets for the live rectification -->
  <exec_depend>rviz</exec_depend>
  <exec_depend>image_proc</exec_depend>

  <test_depend>rostest</test_depend>
  <test_depend>rosunit</test_depend>
  <test_depend>gtest</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
