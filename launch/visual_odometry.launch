<launch>
  <!-- visual_odometry: stereo VO on stereo/{left,right}/image_rect + camera_info; publishes
       vo/odometry, vo/info and tf odom -> base_link (needs tf base_link -> left optical frame). -->
  <arg name="publish_tf" default="true" doc="broadcast odom -> base_link"/>
  <arg name="approximate_sync" default="false" doc="ApproximateTime instead of ExactTime pairing"/>
  <arg name="config" default="$(find satloc)/config/visual_odometry.yaml" doc="parameter file"/>
  <arg name="respawn" default="false"/>
  <node pkg="satloc" type="visual_odometry" name="visual_odometry" output="screen" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <param name="publish_tf" value="$(arg publish_tf)"/>
    <param name="approximate_sync" value="$(arg approximate_sync)"/>
  </node>
</launch>
