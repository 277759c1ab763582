#include "satloc/pf/pf_map.h"

#include <cmath>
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

void PfMap::indexRoad() {
  road_cells.clear();
  if (road.empty()) return;
  for (int r = 0; r < road.rows; ++r) {
    const uint8_t* row = road.ptr<uint8_t>(r);
    for (int c = 0; c < road.cols; ++c) {
      if (row[c]) road_cells.push_back(r * road.cols + c);
    }
  }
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
