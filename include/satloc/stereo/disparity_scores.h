#pragma once
/// @file
/// Scores of a disparity image against ground truth, as the benchmark reports them
/// (DESIGN §9: density_pct, bad3_pct, mae_px).

#include <opencv2/core.hpp>

namespace satloc::stereo {

/// Scores over the pixels with ground truth (inside the region, if one is given).
struct DisparityScores {
  double density_pct = 0.0;  ///< share of pixels with ground truth that have a disparity (%)
  double bad3_pct = 0.0;     ///< share of pixels with ground truth and a disparity, error > 3 px (%)
  double mae_px = 0.0;       ///< mean absolute error over the pixels with ground truth and a disparity
  size_t ground_truth_pixels = 0;  ///< pixels with ground truth that were counted
};

/// Scores `disparity` (CV_32FC1, invalid < 0) against `ground_truth` (CV_32FC1, or CV_8UC1
/// as Middlebury's; a pixel has ground truth where it is finite and > 0) inside `region`
/// (CV_8UC1, non-zero = counted; empty = everywhere). Sizes must match (CV_Assert).
DisparityScores scoreDisparity(const cv::Mat& disparity, const cv::Mat& ground_truth,
                               const cv::Mat& region = cv::Mat(), double bad_threshold_px = 3.0);

}  // namespace satloc::stereo
