#include "satloc/stereo/point_cloud.h"

#include <cmath>

#include "satloc/stereo/mr_sgbm.h"

namespace satloc::stereo {

StereoModel StereoModel::fromProjections(const std::array<double, 12>& p_left,
                                         const std::array<double, 12>& p_right) {
  StereoModel m;
  m.fx = p_left[0];
  m.cx = p_left[2];
  m.fy = p_left[5];
  m.cy = p_left[6];
  if (!(m.fx > 0.0) || !(m.fy > 0.0))
    throw StereoError("stereo: the left camera_info has no projection (P[0] or P[5] is not > 0)");
  if (!(p_right[0] > 0.0))
    throw StereoError("stereo: the right camera_info has no projection (P[0] is not > 0)");
  m.baseline = -p_right[3] / p_right[0];
  if (!(m.baseline > 0.0))
    throw StereoError("stereo: the right camera_info has no baseline (P[3] = -fx * B must be < 0)");
  return m;
}

PointCloud reprojectToCloud(const cv::Mat& disparity, const cv::Mat& colour,
                            const StereoModel& model, const CloudLimits& limits) {
  if (disparity.type() != CV_32FC1) throw StereoError("stereo: the disparity must be CV_32FC1");
  if (!colour.empty() && (colour.size() != disparity.size() ||
                          (colour.type() != CV_8UC1 && colour.type() != CV_8UC3)))
    throw StereoError("stereo: the colour image must be CV_8UC1 or CV_8UC3 of the disparity's size");
  if (!(model.fx > 0.0 && model.fy > 0.0 && model.baseline > 0.0))
    throw StereoError("stereo: the stereo model needs fx, fy and baseline > 0");
  PointCloud cloud;
  // At most a point a pixel: reserved once (the pages no point reaches are never touched),
  // rather than grown by copies, about twenty of them for a 1024x768 frame's cloud.
  cloud.xyz.reserve(disparity.total());
  cloud.rgb.reserve(disparity.total());
  const double fb = model.fx * model.baseline;
  // Disparities outside (fb / max_depth, fb / min_depth] fall outside the range limits.
  const double d_min = fb / limits.max_depth;
  const double d_max = limits.min_depth > 0.0 ? fb / limits.min_depth : INFINITY;
  for (int v = 0; v < disparity.rows; ++v) {
    const float* row = disparity.ptr<float>(v);
    for (int u = 0; u < disparity.cols; ++u) {
      const double d = row[u];
      if (!(d > 0.0) || d < d_min || d > d_max) continue;  // also drops NaN
      const double z = fb / d;
      cloud.xyz.emplace_back(static_cast<float>((u - model.cx) * z / model.fx),
                             static_cast<float>((v - model.cy) * z / model.fy),
                             static_cast<float>(z));
      if (colour.empty()) {
        cloud.rgb.emplace_back(255, 255, 255);
      } else if (colour.type() == CV_8UC1) {
        const uint8_t g = colour.at<uint8_t>(v, u);
        cloud.rgb.emplace_back(g, g, g);
      } else {
        const cv::Vec3b bgr = colour.at<cv::Vec3b>(v, u);
        cloud.rgb.emplace_back(bgr[2], bgr[1], bgr[0]);
      }
    }
  }
  return cloud;
}

}  // namespace satloc::stereo
