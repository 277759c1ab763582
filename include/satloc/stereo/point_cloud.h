#pragma once
/// @file
/// Reprojection of a disparity image to a coloured point cloud in the left optical frame
/// (z forward, x right, y down) through the rectified stereo model.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace satloc::stereo {

/// The rectified stereo camera: the left camera's projection and the baseline.
struct StereoModel {
  double fx = 0.0;        ///< focal length along x (px)
  double fy = 0.0;        ///< focal length along y (px)
  double cx = 0.0;        ///< principal point column (px)
  double cy = 0.0;        ///< principal point row (px)
  double baseline = 0.0;  ///< distance between the optical centres (m), > 0

  /// Builds the model from the 3x4 row-major projection matrices of the rectified left and
  /// right cameras (sensor_msgs/CameraInfo P): fx, fy, cx, cy from the left P, and
  /// baseline = -P_right[3] / P_right[0]. Throws StereoError naming what is wrong (a zero
  /// focal length: an unset camera_info; a zero or negative baseline).
  static StereoModel fromProjections(const std::array<double, 12>& p_left,
                                     const std::array<double, 12>& p_right);

  /// Depth (m) of a disparity d (px) > 0: Z = fx * B / d.
  double depth(double d) const { return fx * baseline / d; }
};

/// Which points reprojectToCloud() keeps.
struct CloudLimits {
  double min_depth = 0.5;   ///< nearest kept depth Z (m)
  double max_depth = 40.0;  ///< farthest kept depth Z (m); far points have large errors
};

/// A ROS-free unorganized point cloud: parallel arrays of positions and colours.
struct PointCloud {
  std::vector<cv::Point3f> xyz;    ///< metres, left optical frame
  std::vector<cv::Vec3b> rgb;      ///< colour of each point, in R, G, B order
  size_t size() const { return xyz.size(); }
};

/// Reprojects every valid pixel of `disparity` (CV_32FC1, full-resolution px; invalid < 0,
/// NaN also dropped): Z = fx B / d, X = (u - cx) Z / fx, Y = (v - cy) Z / fy, keeping
/// min_depth <= Z <= max_depth. Colours come from `colour` (CV_8UC1 grey or BGR CV_8UC3 of
/// the same size; empty = white). Throws StereoError on mismatched inputs.
PointCloud reprojectToCloud(const cv::Mat& disparity, const cv::Mat& colour,
                            const StereoModel& model, const CloudLimits& limits = CloudLimits());

}  // namespace satloc::stereo
