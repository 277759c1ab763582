<class_libraries>
<library path="lib/libsatloc_stereo_depth">
  <class name="satloc/stereo_depth" type="satloc::StereoDepthNodelet" base_class_type="nodelet::Nodelet">
    <description>
      MR-SGBM disparity (stereo/disparity) and the coloured point cloud (stereo/points2) of a
      rectified stereo pair; the same class as the stereo_depth node.
    </description>
  </class>
</library>
<library path="lib/libsatloc_topview_builder">
  <class name="satloc/topview_builder" type="satloc::TopviewBuilderNodelet" base_class_type="nodelet::Nodelet">
    <description>
      The metric top view of stereo/points2, accumulated over the last frames with the VO poses
      (topview/grid, topview/features, topview/image); the same class as the topview_builder node.
    </description>
  </class>
</library>
<library path="lib/libsatloc_visual_odometry">
  <class name="satloc/visual_odometry" type="satloc::VisualOdometryNodelet" base_class_type="nodelet::Nodelet">
    <description>
      Stereo visual odometry (vo/odometry, vo/info, tf odom -> base_link) of a rectified stereo
      pair; the same class as the visual_odometry node.
    </description>
  </class>
</library>
<library path="lib/libsatloc_cloud_mapper">
  <class name="satloc/cloud_mapper" type="satloc::CloudMapperNodelet" base_class_type="nodelet::Nodelet">
    <description>
      The merged 3D map (map/cloud) and the road overlay (map/overlay) of stereo/points2 placed
      by tf; the same class as the cloud_mapper node.
    </description>
  </class>
</library>
</class_libraries>
