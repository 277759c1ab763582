<launch>
  <!-- pf_localizer: the particle filter on vo/odometry, topview/features and the map_server
       layers; publishes pf/pose, pf/particles, pf/path, pf/fix, pf/info and tf map -> odom. -->
  <arg name="init" default="known" doc="known (initialpose or ~init_pose) or global"/>
  <arg name="map" default="" doc="map bundle (folder or map.yaml), read only for its geo_origin"/>
  <arg name="output_dir" default="" doc="where ~save_trajectory and shutdown write the TUM files"/>
  <arg name="config" default="$(find satloc)/config/pf_localizer.yaml" doc="parameter file"/>
  <arg name="respawn" default="false"/>
  <node pkg="satloc" type="pf_localizer" name="pf_localizer" output="screen" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <param name="init_mode" value="$(arg init)"/>
    <param name="map" value="$(arg map)"/>
    <param name="output_dir" value="$(arg output_dir)"/>
  </node>
</launch>
