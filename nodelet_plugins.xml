<library path="lib/libsatloc_stereo_depth">
  <class name="satloc/stereo_depth" type="satloc::StereoDepthNodelet" base_class_type="nodelet::Nodelet">
    <description>
      MR-SGBM disparity (stereo/disparity) and the coloured point cloud (stereo/points2) of a
      rectified stereo pair; the same class as the stereo_depth node.
    </description>
  </class>
</library>
