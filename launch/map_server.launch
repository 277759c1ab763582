<launch>
  <!-- map_server: publishes the map bundle's layers (map/satellite, map/road,
       map/satellite_image), latched, in the map frame. -->
  <arg name="map" doc="map bundle folder or its map.yaml"/>
  <arg name="respawn" default="false"/>
  <node pkg="satloc" type="map_server" name="map_server" output="screen" respawn="$(arg respawn)">
    <rosparam command="load" file="$(find satloc)/config/map_server.yaml"/>
    <rosparam command="load" file="$(find satloc)/config/features.yaml" ns="features"/>
    <param name="map" value="$(arg map)"/>
  </node>
</launch>
