<launch>
  <!-- vehicle: the static transforms base_link -> stereo_{left,right}_optical of
       config/vehicle.yaml (or vehicle:=FILE) on /tf_static. -->
  <arg name="vehicle" default="$(find satloc)/config/vehicle.yaml" doc="YAML with the list 'transforms'"/>
  <arg name="respawn" default="false"/>
  <node pkg="satloc" type="vehicle_tf" name="vehicle_tf" output="screen" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg vehicle)"/>
  </node>
</launch>
