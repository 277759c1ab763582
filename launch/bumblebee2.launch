<launch>
  <!-- bumblebee2: a live BumbleBee2 on stereo/{left,right}/{image_raw,camera_info} and their
       rectification to stereo/{left,right}/image_rect (colour), relative to the namespace
       this file is included in.
       - driver:=true starts scripts/bumblebee2_driver: it runs camera1394stereo_node when
         `rospack find camera1394stereo` finds it; otherwise it prints what to install and
         the topics it expects, and exits (the rectification keeps waiting for another driver).
       - The rectification uses the nodelets of image_proc (debayer, rectify), the way
         stereo_image_proc's own launch file does, but without its disparity and point cloud
         nodelets: stereo_depth publishes stereo/disparity and stereo/points2. -->
  <arg name="driver" default="true" doc="false: another driver publishes stereo/*/image_raw and camera_info"/>
  <arg name="calibration" default="$(find satloc)/config/bumblebee2.yaml" doc="driver parameters and calibration"/>
  <arg name="respawn" default="false"/>

  <node if="$(arg driver)" pkg="satloc" type="bumblebee2_driver" name="bumblebee2_driver" output="screen"
        respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg calibration)"/>
    <param name="calibration" value="$(arg calibration)"/>
    <!-- camera1394stereo publishes under stereo_camera/ -->
    <remap from="stereo_camera/left/image_raw" to="stereo/left/image_raw"/>
    <remap from="stereo_camera/right/image_raw" to="stereo/right/image_raw"/>
    <remap from="stereo_camera/left/camera_info" to="stereo/left/camera_info"/>
    <remap from="stereo_camera/right/camera_info" to="stereo/right/camera_info"/>
  </node>

  <group ns="stereo">
    <include file="$(find satloc)/launch/rectify.launch" ns="left">
      <arg name="respawn" value="$(arg respawn)"/>
    </include>
    <include file="$(find satloc)/launch/rectify.launch" ns="right">
      <arg name="respawn" value="$(arg respawn)"/>
    </include>
  </group>
</launch>
