#pragma once
/// @file
/// The map layers the particle filter weighs particles with: the road likelihood I_RD, the
/// satellite features' distance transform I_MDT and the road mask, as images on one
/// north-up grid (row 0 = north, as geo::GridGeometry).

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "satloc/geo/grid_geometry.h"
#include "satloc/maps/layers.h"

namespace satloc::pf {

/// The layers of one map, all of the size of `grid` (an empty layer = not available).
struct PfMap {
  geo::GridGeometry grid;
  cv::Mat road_likelihood;              ///< CV_32FC1, I_RD in (0, 1]
  /// I_MDT, CV_8UC1 in steps of distance_max_m / 255 (0 on a feature, 255 at the clip):
  /// a quarter of the memory of floats, so the chamfer loop misses the cache less often.
  cv::Mat satellite_features_distance;
  cv::Mat road;                         ///< CV_8UC1, nonzero on the road
  double distance_max_m = 10.0;         ///< the clip of I_MDT; also C_max of the chamfer cost
  std::vector<int32_t> road_cells;      ///< pixel indices (row * width + col) of the road, for sampling
  /// The road's direction on a coarse grid of road_direction_step pixels per cell (about 1 m):
  /// CV_32FC1 yaw in [0, pi) in `map` where the road has one clear direction, NaN elsewhere
  /// (intersections, wide open areas, off the road). Made by indexRoad.
  cv::Mat road_direction;
  int road_direction_step = 1;

  /// Sets satellite_features_distance from I_MDT in metres (CV_32FC1), rounding to the
  /// nearest step; distances beyond distance_max_m clip.
  void setFeatureDistance(const cv::Mat& metres);
  /// Metres per step of satellite_features_distance.
  double featureDistanceStep() const { return distance_max_m / 255.0; }
  /// Fills road_cells and road_direction from `road`. The direction is that of the structure
  /// tensor of the road mask's edges smoothed over `direction_scale_m`, kept where its
  /// coherence (0 isotropic .. 1 one direction) is at least `min_coherence`.
  void indexRoad(double direction_scale_m = 6.0, double min_coherence = 0.6);
  /// The road's direction (yaw in [0, pi)) at pixel (u, v) of the grid, NaN if none.
  float roadDirection(double u, double v) const;
  /// True if map position (x, y) lies on the grid.
  bool contains(double x, double y) const;
  /// @throws std::invalid_argument naming the layer whose size or type disagrees with `grid`.
  void validate() const;
};

/// Builds the layers from a road mask and thresholded satellite features (both CV_8UC1,
/// nonzero = yes, of the grid's size; either may be empty) with the maps module's own
/// distance transforms, so the filter sees what map_server serves. Indexes the road.
PfMap buildPfMap(const geo::GridGeometry& grid, const cv::Mat& road, const cv::Mat& satellite_features,
                 const maps::LayerParams& params);

/// Bilinear sample of a CV_32FC1 image at map position (x, y); `outside` beyond the image.
/// Written by hand (not cv::remap) because it is called per particle per feature point.
float sampleBilinear(const cv::Mat& image, const geo::GridGeometry& grid, double x, double y, float outside);

/// A read-only view of a one-channel image of T (float or uint8_t) for the inner loops (no
/// cv::Mat calls per sample).
template <typename T>
struct ImageView {
  const T* data = nullptr;
  std::size_t stride = 0;  ///< elements per row
  float max_u = -1.0f, max_v = -1.0f;  ///< cols - 1, rows - 1
  explicit ImageView(const cv::Mat& image)
      : data(image.ptr<T>()), stride(image.step1()), max_u(static_cast<float>(image.cols - 1)),
        max_v(static_cast<float>(image.rows - 1)) {}

  /// Bilinear sample at continuous pixel (u, v) (pixel centres on integers); `outside`
  /// where the 2x2 neighbourhood leaves the image.
  float sample(float u, float v, float outside) const {
    if (!(u >= 0.0f && v >= 0.0f && u < max_u && v < max_v)) return outside;
    const int c0 = static_cast<int>(u), r0 = static_cast<int>(v);
    const float fu = u - static_cast<float>(c0), fv = v - static_cast<float>(r0);
    const T* a = data + static_cast<std::size_t>(r0) * stride + c0;
    const T* b = a + stride;
    const float a0 = a[0], a1 = a[1], b0 = b[0], b1 = b[1];
    const float top = a0 + fu * (a1 - a0);
    const float bottom = b0 + fu * (b1 - b0);
    return top + fv * (bottom - top);
  }
};

/// An OccupancyGrid's cells (row 0 = the grid origin, the south edge) as a CV_32FC1 image in
/// north-up order: value = cell * scale, `unknown` where the cell is < 0.
/// @throws std::invalid_argument if data.size() != width * height.
cv::Mat fromOccupancy(const std::vector<int8_t>& data, int width, int height, float scale, float unknown);

}  // namespace satloc::pf
