#pragma once
/// @file
/// Motion blur of a rendered camera image: each pixel averages the scene along the path
/// that its point takes through the image while the camera moves during the exposure.
/// The image is the one rendered at mid-exposure; the point seen at a pixel comes from
/// the exact depth (the sky, depth 0, is infinitely far: only the rotation moves it).

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "satloc/sim/renderer.h"

namespace satloc::sim {

/// The camera's motion over a whole exposure, in its optical frame at mid-exposure
/// (constant velocity: the first half of it before the middle, the second after).
struct ExposureMotion {
  Eigen::Vector3d rotation = Eigen::Vector3d::Zero();     ///< rotation vector, radians
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  ///< metres
};

/// `image` (CV_8UC3 or CV_8UC1) blurred by `motion`, with `depth` (CV_32F, the image's
/// depth): each pixel is the mean of bilinear samples of the image at evenly spaced
/// instants along its displacement over the exposure. The samples are at most 1 px apart
/// on the longest displacement of the pixel's 32 x 32 tile (max(2, ceil(length)) of them,
/// at most `max_samples`, clamped to 2..255); a tile where no pixel moves 0.25 px is
/// copied (a neighbour gets at most 3 % of a pixel's weight there). Samples outside the
/// image take the nearest border pixel.
cv::Mat motion_blur(const cv::Mat& image, const cv::Mat& depth, const CameraModel& camera,
                    const ExposureMotion& motion, int max_samples = 9);

}  // namespace satloc::sim
