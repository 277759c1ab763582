<launch>
  <!-- stereo_depth: MR-SGBM disparity (stereo/disparity) and the coloured point cloud
       (stereo/points2) from stereo/{left,right}/{image_rect,camera_info}, all relative to
       the namespace it is included in (<include ns="..."> or a <group ns="...">). With
       manager:=NAME it loads as the nodelet satloc/stereo_depth into that nodelet manager
       (for example stereo_image_proc's), so images are not copied. -->
  <arg name="manager" default="" doc="nodelet manager to load into; empty = a standalone node"/>
  <arg name="approximate_sync" default="false"/>
  <arg name="config" default="$(find satloc)/config/stereo_depth.yaml"/>
  <arg name="respawn" default="false"/>
  <node if="$(eval manager == '')" pkg="satloc" type="stereo_depth" name="stereo_depth"
        output="screen" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <param name="approximate_sync" value="$(arg approximate_sync)"/>
  </node>
  <node unless="$(eval manager == '')" pkg="nodelet" type="nodelet" name="stereo_depth"
        args="load satloc/stereo_depth $(arg manager)" output="screen" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <param name="approximate_sync" value="$(arg approximate_sync)"/>
  </node>
</launch>
