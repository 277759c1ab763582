<launch>
  <!-- topview_builder: top views of stereo/points2 in base_link (topview/grid,
       topview/features, topview/image), relative to the namespace it is included in; needs
       tf base_link -> the cloud's frame and, to accumulate, odom -> base_link
       (visual_odometry). The features use config/features.yaml, the same operator and
       parameters as map_server's satellite features. With manager:=NAME it loads as the
       nodelet satloc/topview_builder into that manager (stereo_depth's, so that the clouds
       are not copied). -->
  <arg name="manager" default="" doc="nodelet manager to load into; empty = a standalone node"/>
  <arg name="resolution" default="0.25" doc="m per cell; must equal the map bundle's resolution"/>
  <arg name="config" default="$(find satloc)/config/topview_builder.yaml" doc="parameter file"/>
  <arg name="respawn" default="false"/>
  <node if="$(eval manager == '')" pkg="satloc" type="topview_builder" name="topview_builder"
        output="screen" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <rosparam command="load" file="$(find satloc)/config/features.yaml" ns="features"/>
    <param name="resolution" value="$(arg resolution)"/>
  </node>
  <node unless="$(eval manager == '')" pkg="nodelet" type="nodelet" name="topview_builder"
        args="load satloc/topview_builder $(arg manager)" output="screen" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <rosparam command="load" file="$(find satloc)/config/features.yaml" ns="features"/>
    <param name="resolution" value="$(arg resolution)"/>
  </node>
</launch>
