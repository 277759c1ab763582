#pragma once
/// @file
/// Map layers as OccupancyGrid cell values: 0 to 100, -1 for unknown, with the grid's row 0
/// at the origin (the bottom of the image), so image rows are flipped.

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "satloc/maps/map_bundle.h"

namespace satloc::maps {

/// Grey intensity of the satellite image, 0 (black) to 100 (white); -1 where unknown.
cv::Mat satelliteIntensityLayer(const MapBundle& bundle);

/// Road mask: 100 road, 0 off road, -1 unknown. Empty if the bundle has no road.
cv::Mat roadLayer(const MapBundle& bundle);

/// A mask as cell values: 100 where `mask` is nonzero, 0 elsewhere, -1 where `valid` is 0
/// (`valid` empty: everything known).
cv::Mat maskLayer(const cv::Mat& mask, const cv::Mat& valid);

/// A CV_32FC1 layer as cell values round(100 v / full_scale), clipped to 0..100; -1 where
/// `valid` is 0.
cv::Mat scaledLayer(const cv::Mat& values, double full_scale, const cv::Mat& valid);

/// Cell values of a CV_8SC1 layer in OccupancyGrid order (row-major, row 0 = bottom row of
/// the image).
std::vector<int8_t> toOccupancyData(const cv::Mat& layer);

}  // namespace satloc::maps
