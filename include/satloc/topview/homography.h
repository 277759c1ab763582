#pragma once
/// @file
/// The baseline the paper's top view improves on (its Fig. 5): inverse perspective mapping
/// of the camera image through the single homography of a flat ground plane (z = 0 in
/// base_link). Off-plane objects smear along the viewing rays and hills shift the view.

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "satloc/stereo/point_cloud.h"
#include "satloc/topview/top_view.h"

namespace satloc::topview {

/// The 3x3 homography (CV_64FC1) taking a top-view cell (column, row) of `grid` to the
/// left image pixel (u, v) that sees the ground point z = 0 of base_link below that cell.
cv::Mat groundHomography(const geo::GridGeometry& grid, const stereo::StereoModel& camera,
                         const Eigen::Isometry3d& base_T_optical);

/// The flat-ground top view of `image` (CV_8UC3 BGR or CV_8UC1) on the grid of `params`:
/// cells whose ground point is behind the camera, beyond max_range_m or max_width_m, or
/// outside the image are unknown. Features are not computed.
TopView homographyTopView(const cv::Mat& image, const stereo::StereoModel& camera,
                          const Eigen::Isometry3d& base_T_optical, const TopViewParams& params);

}  // namespace satloc::topview
