#include "satloc/maps/layers.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace satloc::maps {
namespace {

cv::Mat disc(double radius_m, double resolution) {
  const int r = std::max(1, static_cast<int>(std::lround(radius_m / resolution)));
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * r + 1, 2 * r + 1});
}

/// Drops connected components smaller than `min_pixels`.
cv::Mat dropSpeckles(const cv::Mat& mask, int min_pixels) {
  if (min_pixels <= 1) return mask;
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  std::vector<uint8_t> keep(n, 0);
  for (int i = 1; i < n; ++i) keep[i] = stats.at<int>(i, cv::CC_STAT_AREA) >= min_pixels ? 255 : 0;
  cv::Mat out(mask.size(), CV_8UC1);
  for (int r = 0; r < mask.rows; ++r) {
    const int* l = labels.ptr<int>(r);
    uint8_t* o = out.ptr<uint8_t>(r);
    for (int c = 0; c < mask.cols; ++c) o[c] = keep[l[c]];
  }
  return out;
}

}  // namespace

cv::Mat featureRegion(const cv::Mat& road, cv::Size size, double resolution, double margin_m) {
  if (road.empty()) return cv::Mat(size, CV_8UC1, cv::Scalar(255));
  cv::Mat region;
  if (margin_m <= 0.0) return road != 0;
  cv::dilate(road != 0, region, disc(margin_m, resolution));
  return region;
}

cv::Mat thresholdFeatures(const cv::Mat& grey, const cv::Mat& region, const cv::Mat& valid,
                          double resolution, const FeatureParams& params) {
  CV_Assert(grey.type() == CV_8UC1 && resolution > 0.0);
  cv::Mat features;
  if (params.mode == FeatureParams::Mode::kGlobal) {
    features = grey > params.global_threshold;
  } else {
    const cv::Mat kernel = disc(params.tophat_radius_m, resolution);
    cv::Mat white;
    cv::morphologyEx(grey, white, cv::MORPH_TOPHAT, kernel);
    features = white > params.tophat_threshold;
    if (params.dark_features) {
      cv::Mat black;
      cv::morphologyEx(grey, black, cv::MORPH_BLACKHAT, kernel);
      features |= black > params.tophat_threshold;
    }
  }
  if (!region.empty()) features &= region != 0;
  if (!valid.empty()) {
    // A pixel next to unknown ones has no reliable background: erode the valid area too.
    cv::Mat known;
    cv::erode(valid != 0, known, disc(params.tophat_radius_m, resolution));
    features &= known;
  }
  const int min_pixels = static_cast<int>(params.min_area_m2 / (resolution * resolution));
  return dropSpeckles(features, min_pixels);
}

cv::Mat distanceToMask(const cv::Mat& mask, double resolution, double max_m) {
  cv::Mat distance(mask.size(), CV_32FC1, cv::Scalar(static_cast<float>(max_m)));
  if (cv::countNonZero(mask) == 0) return distance;
  // distanceTransform measures to the nearest zero pixel: make the mask's pixels the zeros.
  cv::distanceTransform(mask == 0, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  distance *= resolution;
  cv::min(distance, max_m, distance);
  return distance;
}

cv::Mat roadLikelihood(const cv::Mat& road, double resolution, double lambda_m, double floor) {
  CV_Assert(lambda_m > 0.0 && floor > 0.0 && floor <= 1.0);
  // Beyond lambda * ln(1/floor) the floor holds, so the distance can be clipped there.
  const double reach = lambda_m * std::log(1.0 / floor);
  cv::Mat likelihood = distanceToMask(road, resolution, reach + resolution);
  likelihood *= -1.0 / lambda_m;
  cv::exp(likelihood, likelihood);
  cv::max(likelihood, floor, likelihood);
  return likelihood;
}

}  // namespace satloc::maps

#include "satloc/maps/map_bundle.h"

namespace satloc::maps {

cv::Mat satelliteFeatures(const MapBundle& bundle, const LayerParams& params) {
  const double res = bundle.grid.resolution;
  cv::Mat grey;
  cv::cvtColor(bundle.satellite, grey, cv::COLOR_BGR2GRAY);
  const cv::Mat region =
      featureRegion(bundle.road, grey.size(), res, params.features.region_margin_m);
  return thresholdFeatures(grey, region, bundle.satellite_valid, res, params.features);
}

MapLayers buildLayers(const MapBundle& bundle, const LayerParams& params) {
  const double res = bundle.grid.resolution;
  MapLayers layers;
  layers.satellite_features = satelliteFeatures(bundle, params);
  layers.satellite_features_distance =
      distanceToMask(layers.satellite_features, res, params.distance_max_m);
  if (bundle.hasRoad()) {
    layers.road_likelihood = roadLikelihood(bundle.road, res, params.road_lambda_m, params.road_floor);
  }
  return layers;
}

}  // namespace satloc::maps
