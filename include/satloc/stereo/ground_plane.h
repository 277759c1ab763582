#pragma once
/// @file
/// RANSAC fit of the ground plane to a stereo point cloud, for plausibility checks of
/// real stereo without ground truth (camera height and tilt).

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace satloc::stereo {

/// A plane n . p + offset = 0 in the left optical frame (y down).
struct GroundPlane {
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< unit, pointing up (n.y < 0)
  double offset = 0.0;    ///< so that |offset| is the camera's distance to the plane (m)
  size_t inliers = 0;     ///< points within the RANSAC threshold of the refined plane

  /// Camera height above the plane (m): its distance, as the optical centre is the origin.
  double cameraHeight() const;
  /// Angle (deg) between the normal and the optical frame's vertical (the y axis).
  double tiltDeg() const;
};

/// Settings of fitGroundPlane().
struct GroundPlaneFit {
  double min_depth = 5.0;         ///< only points with Z in [min_depth, max_depth] (m)
  double max_depth = 20.0;
  double threshold = 0.05;        ///< inlier distance (m)
  int iterations = 500;           ///< RANSAC samples
  /// Candidate planes must be within this angle (deg) of horizontal, so that a wall or a
  /// car side with many points never wins over the road.
  double max_tilt_deg = 20.0;
  uint32_t seed = 1;              ///< RNG seed: the fit is deterministic
};

/// Fits the dominant near-horizontal plane below the camera with RANSAC, then refines it by
/// least squares on the inliers. Returns a plane with 0 inliers if no candidate was found.
GroundPlane fitGroundPlane(const std::vector<cv::Point3f>& points,
                           const GroundPlaneFit& fit = GroundPlaneFit());

}  // namespace satloc::stereo
