<launch>
  <!-- demo: the demo drive (make demo makes it in data/demo) with rviz. init:=known starts the
       filter at the drive's first ground-truth pose (scripts/initial_pose), as localize does.
         roslaunch satloc demo.launch                    (data/demo of the source tree)
         roslaunch satloc demo.launch dataset:=/path/to/dataset init:=global -->
  <arg name="dataset" default="$(optenv SATLOC_REPO)/data/demo" doc="dataset folder (drive.bag, map/, ground_truth.tum)"/>
  <arg name="init" default="known" doc="known (from ground_truth.tum) or global"/>
  <arg name="rviz" default="true"/>
  <arg name="ns" default="satloc"/>
  <arg name="respawn" default="false"/>
  <include file="$(find satloc)/launch/localize.launch">
    <arg name="bag" value="$(arg dataset)/drive.bag"/>
    <arg name="map" value="$(arg dataset)/map"/>
    <arg name="init" value="$(arg init)"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="ns" value="$(arg ns)"/>
    <arg name="respawn" value="$(arg respawn)"/>
  </include>
  <node if="$(eval init == 'known')" ns="$(arg ns)" pkg="satloc" type="initial_pose" name="initial_pose"
        args="$(arg dataset)/ground_truth.tum" output="screen"/>
</launch>
