#include "satloc/maps/occupancy.h"

#include <opencv2/imgproc.hpp>

namespace satloc::maps {

cv::Mat satelliteIntensityLayer(const MapBundle& bundle) {
  cv::Mat grey, layer;
  cv::cvtColor(bundle.satellite, grey, cv::COLOR_BGR2GRAY);
  grey.convertTo(layer, CV_8SC1, 100.0 / 255.0);  // rounds to the nearest of 0..100
  layer.setTo(-1, bundle.satellite_valid == 0);
  return layer;
}

cv::Mat roadLayer(const MapBundle& bundle) {
  if (!bundle.hasRoad()) return {};
  return maskLayer(bundle.road, bundle.road_valid);
}

cv::Mat maskLayer(const cv::Mat& mask, const cv::Mat& valid) {
  cv::Mat layer(mask.size(), CV_8SC1, cv::Scalar(0));
  layer.setTo(100, mask != 0);
  if (!valid.empty()) layer.setTo(-1, valid == 0);
  return layer;
}

cv::Mat scaledLayer(const cv::Mat& values, double full_scale, const cv::Mat& valid) {
  CV_Assert(values.type() == CV_32FC1 && full_scale > 0.0);
  // Row by row: a whole-image float temporary of a large map would be hundreds of MB.
  cv::Mat layer(values.size(), CV_8SC1), clipped;
  for (int r = 0; r < values.rows; ++r) {
    cv::min(cv::max(values.row(r), 0.0), full_scale, clipped);
    cv::Mat out = layer.row(r);
    clipped.convertTo(out, CV_8SC1, 100.0 / full_scale);
    if (!valid.empty()) out.setTo(-1, valid.row(r) == 0);
  }
  return layer;
}

std::vector<int8_t> toOccupancyData(const cv::Mat& layer) {
  CV_Assert(layer.type() == CV_8SC1);
  std::vector<int8_t> data(static_cast<size_t>(layer.rows) * layer.cols);
  for (int r = 0; r < layer.rows; ++r) {
    const int8_t* src = layer.ptr<int8_t>(layer.rows - 1 - r);
    std::copy(src, src + layer.cols, data.begin() + static_cast<size_t>(r) * layer.cols);
  }
  return data;
}

}  // namespace satloc::maps
