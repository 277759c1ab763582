<launch>
  <!-- visual_odometry: stereo VO on stereo/{left,right}/image_rect + camera_info; publishes
       vo/odometry, vo/info and tf odom -> base_link (needs tf base_link -> left optical frame).
       With manager:=NAME it loads as the nodelet satloc/visual_odometry into that manager
       (stereo_depth's or stereo_image_proc's), so the images are not copied. -->
  <arg name="manager" default="" doc="nodelet manager to load into; empty = a standalone node"/>
  <arg name="publish_tf" default="true" doc="broadcast odom -> base_link"/>
  <arg name="approximate_sync" default="false" doc="ApproximateTime instead of ExactTime pairing"/>
  <arg name="config" default="$(find satloc)/config/visual_odometry.yaml" doc="parameter file"/>
  <arg name="respawn" default="false"/>
  <node if="$(eval manager == '')" pkg="satloc" type="visual_odometry" name="visual_odometry" output="screen"
        respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <param name="publish_tf" value="$(arg publish_tf)"/>
    <param name="approximate_sync" value="$(arg approximate_sync)"/>
  </node>
  <node unless="$(eval manager == '')" pkg="nodelet" type="nodelet" name="visual_odometry"
        args="load satloc/visual_odometry $(arg manager)" output="screen" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <param name="publish_tf" value="$(arg publish_tf)"/>
    <param name="approximate_sync" value="$(arg approximate_sync)"/>
  </node>
</launch>
