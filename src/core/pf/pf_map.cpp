#include "satloc/pf/pf_map.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace satloc::pf {
namespace {

void checkLayer(const cv::Mat& layer, int type, const geo::GridGeometry& grid, const char* name) {
  if (layer.empty()) return;
  if (layer.type() != type || layer.cols != grid.width || layer.rows != grid.height) {
    throw std::invalid_argument(std::string("pf map layer ") + name + " is " + std::to_string(layer.cols) + " x " +
                                std::to_string(layer.rows) + " of type " + std::to_string(layer.type()) +
                                ", the grid is " + std::to_string(grid.width) + " x " +
                                std::to_string(grid.height) + " (type " + std::to_string(type) + " expected)");
  }
}

}  // namespace

void PfMap::indexRoad(double direction_scale_m, double min_coherence) {
  road_cells.clear();
  road_direction.release();
  if (road.empty()) return;
  for (int r = 0; r < road.rows; ++r) {
    const uint8_t* row = road.ptr<uint8_t>(r);
    for (int c = 0; c < road.cols; ++c) {
      if (row[c]) road_cells.push_back(r * road.cols + c);
    }
  }
  // The structure tensor of the road mask on a grid of about 1 m: the smoothed gradients of
  // the road's edges point across the road, so the road runs perpendicular to the dominant one.
  road_direction_step = std::max(1, static_cast<int>(std::lround(1.0 / grid.resolution)));
  const double cell_m = road_direction_step * grid.resolution;
  cv::Mat mask, small, gx, gy;
  road.convertTo(mask, CV_32F, 1.0 / 255.0);
  cv::resize(mask, small, cv::Size(std::max(1, road.cols / road_direction_step), std::max(1, road.rows / road_direction_step)),
             0.0, 0.0, cv::INTER_AREA);
  cv::Sobel(small, gx, CV_32F, 1, 0, 3);
  cv::Sobel(small, gy, CV_32F, 0, 1, 3);
  cv::Mat jxx = gx.mul(gx), jyy = gy.mul(gy), jxy = gx.mul(gy);
  const double sigma = std::max(0.5, direction_scale_m / cell_m);
  for (cv::Mat* j : {&jxx, &jyy, &jxy}) cv::GaussianBlur(*j, *j, cv::Size(0, 0), sigma);
  road_direction.create(small.size(), CV_32FC1);
  constexpr double kPi = 3.14159265358979323846;
  for (int r = 0; r < small.rows; ++r) {
    for (int c = 0; c < small.cols; ++c) {
      const double a = jxx.at<float>(r, c), b = jyy.at<float>(r, c), d = jxy.at<float>(r, c);
      const double trace = a + b, aniso = std::sqrt((a - b) * (a - b) + 4.0 * d * d);
      float& out = road_direction.at<float>(r, c);
      if (!(trace > 1e-6) || aniso < min_coherence * trace) {
        out = std::numeric_limits<float>::quiet_NaN();
        continue;
      }
      // Gradient angle in image axes (u east, v south); the road is perpendicular. In `map`
      // (y north) an image angle phi is the yaw -phi.
      const double road_image = 0.5 * std::atan2(2.0 * d, a - b) + 0.5 * kPi;
      double yaw = std::fmod(-road_image, kPi);
      if (yaw < 0.0) yaw += kPi;
      out = static_cast<float>(yaw);
    }
  }
}

float PfMap::roadDirection(double u, double v) const {
  if (road_direction.empty()) return std::numeric_limits<float>::quiet_NaN();
  const int c = static_cast<int>(std::floor((u + 0.5) / road_direction_step));
  const int r = static_cast<int>(std::floor((v + 0.5) / road_direction_step));
  if (c < 0 || r < 0 || c >= road_direction.cols || r >= road_direction.rows) return std::numeric_limits<float>::quiet_NaN();
  return road_direction.at<float>(r, c);
}

void PfMap::setFeatureDistance(const cv::Mat& metres) {
  if (metres.type() != CV_32FC1) throw std::invalid_argument("pf map: I_MDT in metres must be CV_32FC1");
  // convertTo rounds to the nearest step and saturates at 255 (the clip).
  metres.convertTo(satellite_features_distance, CV_8UC1, 1.0 / featureDistanceStep());
}

bool PfMap::contains(double x, double y) const {
  return grid.contains(grid.mapToPixel(Eigen::Vector2d(x, y)));
}

void PfMap::validate() const {
  if (grid.width <= 0 || grid.height <= 0 || !(grid.resolution > 0.0)) {
    throw std::invalid_argument("pf map grid is empty or has a resolution <= 0");
  }
  if (!(distance_max_m > 0.0)) throw std::invalid_argument("pf map distance_max_m must be > 0");
  checkLayer(road_likelihood, CV_32FC1, grid, "road_likelihood");
  checkLayer(satellite_features_distance, CV_8UC1, grid, "satellite_features_distance");
  checkLayer(road, CV_8UC1, grid, "road");
}

PfMap buildPfMap(const geo::GridGeometry& grid, const cv::Mat& road, const cv::Mat& satellite_features,
                 const maps::LayerParams& params) {
  PfMap map;
  map.grid = grid;
  map.distance_max_m = params.distance_max_m;
  if (!road.empty()) {
    map.road = road != 0;
    map.road_likelihood = maps::roadLikelihood(map.road, grid.resolution, params.road_lambda_m, params.road_floor);
  }
  if (!satellite_features.empty()) {
    map.setFeatureDistance(maps::distanceToMask(satellite_features, grid.resolution, params.distance_max_m));
  }
  map.validate();
  map.indexRoad();
  return map;
}

float sampleBilinear(const cv::Mat& image, const geo::GridGeometry& grid, double x, double y, float outside) {
  // Continuous pixel coordinates with pixel centres on integers (GridGeometry's convention).
  const double u = (x - grid.origin.x()) / grid.resolution - 0.5;
  const double v = grid.height - (y - grid.origin.y()) / grid.resolution - 0.5;
  return ImageView<float>(image).sample(static_cast<float>(u), static_cast<float>(v), outside);
}

cv::Mat fromOccupancy(const std::vector<int8_t>& data, int width, int height, float scale, float unknown) {
  if (width <= 0 || height <= 0 || data.size() != static_cast<std::size_t>(width) * height) {
    throw std::invalid_argument("occupancy grid of " + std::to_string(width) + " x " + std::to_string(height) +
                                " cells has " + std::to_string(data.size()) + " values");
  }
  cv::Mat image(height, width, CV_32FC1);
  for (int r = 0; r < height; ++r) {
    // Grid row 0 is the south edge: it becomes the image's last row.
    const int8_t* src = data.data() + static_cast<std::size_t>(height - 1 - r) * width;
    float* dst = image.ptr<float>(r);
    for (int c = 0; c < width; ++c) dst[c] = src[c] < 0 ? unknown : src[c] * scale;
  }
  return image;
}

}  // namespace satloc::pf
