<launch>
  <!-- localize: the bring-up (DESIGN §7). Under the namespace ns:
       map_server -> (map layers) -> pf_localizer; stereo_depth -> stereo/points2 ->
       topview_builder -> topview/features -> pf_localizer; visual_odometry -> vo/odometry and
       tf odom -> base_link; vehicle_tf -> tf base_link -> stereo_{left,right}_optical;
       cloud_mapper -> map/cloud, map/overlay. By default (nodelets:=true) stereo_depth,
       visual_odometry, topview_builder and cloud_mapper are nodelets in ns/nodelet_manager.
       The stereo frames come from one of:
       - bag:=FILE  rosbag play (with clock) of a dataset's drive.bag;
       - live:=true a BumbleBee2 (launch/bumblebee2.launch: camera1394stereo when installed,
                    or any driver on stereo/{left,right}/{image_raw,camera_info}), rectified
                    by image_proc;
       - neither    someone else publishes stereo/{left,right}/{image_rect,camera_info}
                    (the localize tool does, frame by frame).
       Examples:
         roslaunch satloc localize.launch bag:=$PWD/data/demo/drive.bag map:=$PWD/data/demo/map rviz:=true
         roslaunch satloc localize.launch live:=true map:=/path/to/bundle init:=global -->
  <arg name="map" doc="map bundle folder (map.yaml, satellite and road images)"/>
  <arg name="bag" default="" doc="a drive.bag to play; empty = no player"/>
  <arg name="live" default="false" doc="start the BumbleBee2 bring-up (driver + rectification)"/>
  <arg name="rviz" default="false" doc="start rviz with rviz/satloc.rviz"/>
  <arg name="init" default="known" doc="known (initialpose, e.g. rviz's 2D Pose Estimate, or init_pose) or global"/>
  <arg name="init_pose" default="" doc="'x, y, yaw' (m, m, rad in map) for init:=known; empty = wait for initialpose"/>
  <arg name="use_sim_time" default="$(eval bag != '')" doc="use the bag's /clock (default: true with bag:=)"/>
  <arg name="ns" default="satloc" doc="namespace of all the nodes and topics"/>
  <arg name="respawn" default="false" doc="respawn every node that dies"/>
  <arg name="resolution" default="0.25" doc="m per cell of the top views; must equal the bundle's resolution"/>
  <arg name="output_dir" default="" doc="where pf_localizer writes trajectory_pf_{online,smoothed}.tum"/>
  <arg name="distance_max_m" default="2.0" doc="full scale of map/satellite_features_distance, given to both
       map_server and pf_localizer so that they agree"/>
  <arg name="rate" default="1.0" doc="bag playback speed (rosbag play -r)"/>
  <arg name="bag_delay" default="5.0" doc="s between bringing the nodes up and playing the bag"/>
  <arg name="static_tf" default="true" doc="publish config/vehicle.yaml (false: the data brings its /tf_static)"/>
  <arg name="vehicle" default="$(find satloc)/config/vehicle.yaml" doc="the vehicle's static transforms"/>
  <arg name="calibration" default="$(find satloc)/config/bumblebee2.yaml" doc="live: driver parameters + calibration"/>
  <arg name="driver" default="true" doc="live: start the BumbleBee2 driver (false: another driver runs)"/>
  <arg name="rviz_config" default="$(find satloc)/rviz/satloc.rviz"/>
  <arg name="record_pf_inputs" default="" doc="a bag path: record pf_localizer's inputs there (vo/odometry,
       topview/features and the map layers), for bench/pf_replay.py; empty = no recording"/>
  <arg name="publish_tf" default="true" doc="pf_localizer broadcasts map -> odom (false: another node, e.g.
       robot_localization fusing pf/pose and vo/odometry, publishes it)"/>
  <arg name="mapper" default="true" doc="start cloud_mapper (map/cloud, map/overlay; ~save into output_dir)"/>
  <arg name="nodelets" default="true" doc="run stereo_depth, visual_odometry, topview_builder and cloud_mapper as
       nodelets in one manager (ns/nodelet_manager), which hands images and clouds over without copies;
       false = one process each (a crash then takes only that node down)"/>
  <arg if="$(arg nodelets)" name="manager" value="nodelet_manager"/>
  <arg unless="$(arg nodelets)" name="manager" value=""/>

  <param name="/use_sim_time" value="$(arg use_sim_time)"/>

  <group ns="$(arg ns)">
    <include if="$(arg static_tf)" file="$(find satloc)/launch/vehicle.launch">
      <arg name="vehicle" value="$(arg vehicle)"/>
      <arg name="respawn" value="$(arg respawn)"/>
    </include>

    <include file="$(find satloc)/launch/map_server.launch">
      <arg name="map" value="$(arg map)"/>
      <arg name="respawn" value="$(arg respawn)"/>
    </include>
    <param name="map_server/distance_max_m" value="$(arg distance_max_m)" type="double"/>

    <node if="$(arg nodelets)" pkg="nodelet" type="nodelet" name="nodelet_manager" args="manager" output="screen"
          respawn="$(arg respawn)">
      <!-- each nodelet's callbacks run one at a time; 4 threads let the four run side by side -->
      <param name="num_worker_threads" value="4"/>
    </node>

    <include file="$(find satloc)/launch/stereo_depth.launch">
      <arg name="manager" value="$(arg manager)"/>
      <arg name="respawn" value="$(arg respawn)"/>
    </include>

    <include file="$(find satloc)/launch/visual_odometry.launch">
      <arg name="manager" value="$(arg manager)"/>
      <arg name="respawn" value="$(arg respawn)"/>
    </include>

    <include file="$(find satloc)/launch/topview_builder.launch">
      <arg name="manager" value="$(arg manager)"/>
      <arg name="resolution" value="$(arg resolution)"/>
      <arg name="respawn" value="$(arg respawn)"/>
    </include>

    <!-- map:= gives pf_localizer the bundle's geo_origin (for gps/fix and pf/fix). -->
    <include file="$(find satloc)/launch/pf_localizer.launch">
      <arg name="init" value="$(arg init)"/>
      <arg name="map" value="$(arg map)"/>
      <arg name="output_dir" value="$(arg output_dir)"/>
      <arg name="respawn" value="$(arg respawn)"/>
    </include>
    <param name="pf_localizer/distance_max_m" value="$(arg distance_max_m)" type="double"/>
    <param name="pf_localizer/publish_tf" value="$(arg publish_tf)" type="bool"/>
    <rosparam if="$(eval init_pose != '')" param="pf_localizer/init_pose" subst_value="true">[$(arg init_pose)]</rosparam>

    <include if="$(arg mapper)" file="$(find satloc)/launch/cloud_mapper.launch">
      <arg name="manager" value="$(arg manager)"/>
      <arg if="$(eval output_dir != '')" name="save_dir" value="$(arg output_dir)"/>
      <arg name="respawn" value="$(arg respawn)"/>
    </include>

    <!-- pf_localizer's inputs, for replaying the filter alone (bench/pf_replay.py). The layers are
         latched: recorded once. lz4 because the layers are mostly constant cells. -->
    <node if="$(eval record_pf_inputs != '')" pkg="rosbag" type="record" name="pf_inputs_recorder"
          args="--lz4 --output-name=$(arg record_pf_inputs) vo/odometry topview/features map/road_likelihood
                map/satellite_features_distance map/road map/satellite_features"/>

    <include if="$(arg live)" file="$(find satloc)/launch/bumblebee2.launch">
      <arg name="driver" value="$(arg driver)"/>
      <arg name="calibration" value="$(arg calibration)"/>
      <arg name="respawn" value="$(arg respawn)"/>
    </include>

    <!-- rosbag play advertises a relative "clock": in the namespace it must go to /clock -->
    <node if="$(eval bag != '')" pkg="rosbag" type="play" name="player" output="screen"
          args="--clock --rate=$(arg rate) --delay=$(arg bag_delay) $(arg bag)">
      <remap from="clock" to="/clock"/>
    </node>

    <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(arg rviz_config)"
          respawn="$(arg respawn)"/>
    <!-- vo/path: the odometry alone, from the filter's start estimate (for rviz) -->
    <node if="$(arg rviz)" pkg="satloc" type="vo_path" name="vo_path" respawn="$(arg respawn)"/>
  </group>
</launch>
