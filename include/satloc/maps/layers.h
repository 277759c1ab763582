#pragma once
/// @file
/// The map layers of the paper, all at the map's resolution with distances in metres:
/// the thresholded on-road visual features, their distance transform I_MDT, and the road
/// likelihood I_RD. The thresholding operator is the one the top view builder applies to
/// its own views, so that top-view and satellite features are comparable.

#include <opencv2/core.hpp>

namespace satloc::maps {

/// How on-road visual features (markings, patches, edges) are cut from grey intensities.
struct FeatureParams {
  enum class Mode {
    kGlobal,  ///< the paper: intensity above `global_threshold`
    kTopHat,  ///< local: intensity above the local background (white/black top-hat)
  };
  Mode mode = Mode::kTopHat;
  double global_threshold = 190.0;  ///< grey level 0-255, for kGlobal
  double tophat_radius_m = 0.6;     ///< structuring element radius; wider features are background
  double tophat_threshold = 30.0;   ///< grey levels above (or below) the local background
  bool dark_features = false;       ///< also keep features darker than their surroundings
  double region_margin_m = 1.5;     ///< the road mask is dilated by this before restricting
  double min_area_m2 = 0.02;        ///< connected features smaller than this are dropped
};

/// Parameters of the derived layers.
struct LayerParams {
  FeatureParams features;
  double road_lambda_m = 3.0;        ///< I_RD = exp(-d / lambda) at distance d from the road
  double road_floor = 1e-3;          ///< I_RD never drops below this (a particle is penalized, not killed)
  double distance_max_m = 10.0;      ///< distances are clipped here (and scaled to 0-100 by it)
};

/// The region where features count: `road` (CV_8UC1, nonzero = road) dilated by
/// `margin_m`; the whole image if `road` is empty.
cv::Mat featureRegion(const cv::Mat& road, cv::Size size, double resolution, double margin_m);

/// Thresholds grey intensities (CV_8UC1) into features (CV_8UC1: 255 feature, 0 none)
/// inside `region` and where `valid` (both CV_8UC1, nonzero = yes; empty = everywhere).
cv::Mat thresholdFeatures(const cv::Mat& grey, const cv::Mat& region, const cv::Mat& valid,
                          double resolution, const FeatureParams& params);

/// Euclidean distance in metres (CV_32FC1) from every pixel to the nearest nonzero pixel of
/// `mask`, clipped at `max_m`. All `max_m` if the mask is empty.
cv::Mat distanceToMask(const cv::Mat& mask, double resolution, double max_m);

/// I_RD: exp(-d / lambda) of the distance d to the road, floored (CV_32FC1, 1 on the road).
cv::Mat roadLikelihood(const cv::Mat& road, double resolution, double lambda_m, double floor);

}  // namespace satloc::maps

namespace satloc::maps {

struct MapBundle;

/// The derived layers of a bundle (CV_8UC1 masks, CV_32FC1 metres or likelihoods).
struct MapLayers {
  cv::Mat satellite_features;           ///< I_TT of the map: 255 feature
  cv::Mat satellite_features_distance;  ///< I_MDT, metres, clipped at distance_max_m
  cv::Mat road_likelihood;              ///< I_RD; empty if the bundle has no road
};

/// The satellite image's features (CV_8UC1, 255 = feature): I_TT of the map alone.
cv::Mat satelliteFeatures(const MapBundle& bundle, const LayerParams& params);

/// Builds the derived layers of `bundle`.
MapLayers buildLayers(const MapBundle& bundle, const LayerParams& params);

}  // namespace satloc::maps
