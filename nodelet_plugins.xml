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
</class_libraries>
