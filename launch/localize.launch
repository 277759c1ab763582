<launch>
  <!-- localize: the whole chain on stereo/{left,right}/{image_rect,camera_info}:
       map_server -> (map layers) -> pf_localizer; stereo_depth -> stereo/points2 ->
       topview_builder -> topview/features -> pf_localizer; visual_odometry -> vo/odometry
       and tf odom -> base_link. The tf base_link -> camera comes from the data (/tf_static).
       The localize tool includes this file and plays the bag itself (lockstep). -->
  <arg name="map" doc="map bundle folder (map.yaml, satellite and road images)"/>
  <arg name="resolution" doc="m per cell of the top views; must equal the bundle's resolution"/>
  <arg name="init" default="known" doc="known (initialpose) or global (uniform over the roads)"/>
  <arg name="output_dir" default="" doc="where pf_localizer writes trajectory_pf_{online,smoothed}.tum"/>
  <arg name="distance_max_m" default="2.0" doc="full scale of map/satellite_features_distance, given to both
       map_server and pf_localizer so that they agree"/>
  <arg name="respawn" default="false"/>

  <include file="$(find satloc)/launch/map_server.launch">
    <arg name="map" value="$(arg map)"/>
    <arg name="respawn" value="$(arg respawn)"/>
  </include>
  <param name="map_server/distance_max_m" value="$(arg distance_max_m)" type="double"/>

  <include file="$(find satloc)/launch/stereo_depth.launch">
    <arg name="respawn" value="$(arg respawn)"/>
  </include>

  <include file="$(find satloc)/launch/visual_odometry.launch">
    <arg name="respawn" value="$(arg respawn)"/>
  </include>

  <include file="$(find satloc)/launch/topview_builder.launch">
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
</launch>
