<launch>
  <!-- rectify: one camera's image_raw (Bayer, colour or mono) + camera_info -> image_rect
       (colour when the camera is colour), with image_proc's debayer and rectify nodelets in
       one manager, so the images are not copied between them. Include it in the camera's
       namespace (stereo/left, stereo/right). -->
  <arg name="respawn" default="false"/>
  <arg if="$(arg respawn)" name="bond" value=""/>
  <arg unless="$(arg respawn)" name="bond" value="--no-bond"/>
  <node pkg="nodelet" type="nodelet" name="rectify_manager" args="manager" output="screen"
        respawn="$(arg respawn)"/>
  <node pkg="nodelet" type="nodelet" name="debayer" output="screen" respawn="$(arg respawn)"
        args="load image_proc/debayer rectify_manager $(arg bond)"/>
  <node pkg="nodelet" type="nodelet" name="rectify" output="screen" respawn="$(arg respawn)"
        args="load image_proc/rectify rectify_manager $(arg bond)">
    <remap from="image_mono" to="image_color"/>
  </node>
</launch>
