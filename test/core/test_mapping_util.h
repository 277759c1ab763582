// Test helpers shared by the mapping gtests: a cloud of given points in one colour, and the
// identity pose.
#pragma once

#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "satloc/stereo/point_cloud.h"

namespace satloc::mapping::test {

inline satloc::stereo::PointCloud cloudOf(const std::vector<cv::Point3f>& xyz, cv::Vec3b rgb = {10, 20, 30}) {
  satloc::stereo::PointCloud c;
  c.xyz = xyz;
  c.rgb.assign(xyz.size(), rgb);
  return c;
}

inline const Eigen::Isometry3d kIdentity = Eigen::Isometry3d::Identity();

}  // namespace satloc::mapping::test
