<launch>
  <!-- cloud_mapper: the merged 3D map (map/cloud) and the road overlay (map/overlay) of the
       drive from stereo/points2, placed by tf map -> the cloud's frame (pf_localizer's
       map -> odom and visual_odometry's odom -> base_link), over map_server's map/satellite
       and map/satellite_image. Service ~save writes the PLY and the overlay PNG. With
       manager:=NAME it loads as the nodelet satloc/cloud_mapper into that manager
       (stereo_depth's), so the clouds are not copied. -->
  <arg name="manager" default="" doc="nodelet manager to load into; empty = a standalone node"/>
  <arg name="config" default="$(find satloc)/config/cloud_mapper.yaml" doc="parameter file"/>
  <arg name="save_dir" default="cloud_mapper" doc="folder ~save writes to (relative: to ROS_HOME)"/>
  <arg name="respawn" default="false"/>
  <node if="$(eval manager == '')" pkg="satloc" type="cloud_mapper" name="cloud_mapper" output="screen"
        respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <param name="save_dir" value="$(arg save_dir)"/>
  </node>
  <node unless="$(eval manager == '')" pkg="nodelet" type="nodelet" name="cloud_mapper"
        args="load satloc/cloud_mapper $(arg manager)" output="screen" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <param name="save_dir" value="$(arg save_dir)"/>
  </node>
</launch>
