#include "satloc/topview/homography.h"

#include <opencv2/imgproc.hpp>

#include <stdexcept>

namespace satloc::topview {

cv::Mat groundHomography(const geo::GridGeometry& grid, const stereo::StereoModel& camera,
                         const Eigen::Isometry3d& base_T_optical) {
  // Cell (c, r) -> ground point (x, y, 0) in base_link (the GridGeometry placement) ->
  // optical frame -> pixel: a product of three 3x3 maps, one homography.
  Eigen::Matrix3d cell_to_ground;
  cell_to_ground << grid.resolution, 0.0, grid.origin.x() + 0.5 * grid.resolution,
      0.0, -grid.resolution, grid.origin.y() + (grid.height - 0.5) * grid.resolution,
      0.0, 0.0, 1.0;
  const Eigen::Isometry3d optical_T_base = base_T_optical.inverse();
  Eigen::Matrix3d ground_to_optical;  // columns: images of x, y and the origin of z = 0
  ground_to_optical.col(0) = optical_T_base.linear().col(0);
  ground_to_optical.col(1) = optical_T_base.linear().col(1);
  ground_to_optical.col(2) = optical_T_base.translation();
  Eigen::Matrix3d K;
  K << camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0;
  const Eigen::Matrix3d H = K * ground_to_optical * cell_to_ground;
  cv::Mat out(3, 3, CV_64FC1);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out.at<double>(r, c) = H(r, c);
  return out;
}

TopView homographyTopView(const cv::Mat& image, const stereo::StereoModel& camera,
                          const Eigen::Isometry3d& base_T_optical, const TopViewParams& p) {
  validate(p);
  if (image.empty() || (image.type() != CV_8UC3 && image.type() != CV_8UC1)) {
    throw std::invalid_argument("homography top view: the image must be CV_8UC3 or CV_8UC1");
  }
  TopView view;
  view.grid = topViewGrid(p);
  const cv::Size size(view.grid.width, view.grid.height);
  const cv::Mat H = groundHomography(view.grid, camera, base_T_optical);
  cv::Mat bgr = image;
  if (image.type() == CV_8UC1) cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  cv::warpPerspective(bgr, view.bgr, H, size, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                      cv::BORDER_CONSTANT, cv::Scalar::all(0));
  cv::Mat inside(image.size(), CV_8UC1, cv::Scalar(255));
  cv::warpPerspective(inside, view.known, H, size, cv::INTER_NEAREST | cv::WARP_INVERSE_MAP,
                      cv::BORDER_CONSTANT, cv::Scalar(0));
  // The homography also maps ground behind the camera (negative depth) into the image, and
  // far cells are just smears: apply the same limits as the point-cloud view.
  const Eigen::Isometry3d optical_T_base = base_T_optical.inverse();
  for (int r = 0; r < size.height; ++r) {
    for (int c = 0; c < size.width; ++c) {
      const Eigen::Vector2d xy = view.grid.pixelToMap(Eigen::Vector2d(c, r));
      const double depth = (optical_T_base * Eigen::Vector3d(xy.x(), xy.y(), 0.0)).z();
      if (depth <= 0.1 || xy.norm() > p.max_range_m || std::abs(xy.y()) > p.max_width_m) {
        view.known.at<uint8_t>(r, c) = 0;
      }
    }
  }
  view.bgr.setTo(cv::Scalar::all(0), view.known == 0);
  cv::cvtColor(view.bgr, view.grey, cv::COLOR_BGR2GRAY);
  return view;
}

}  // namespace satloc::topview
