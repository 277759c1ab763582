/**
 * @file matching.h
 * @brief Circular matching over two consecutive rectified stereo pairs, as in StereoScan:
 *        left(t-1) -> right(t-1) -> right(t) -> left(t) -> left(t-1), kept only when the
 *        circle closes; then match bucketing and sub-pixel refinement.
 */
#pragma once

#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "satloc/odometry/features.h"
#include "satloc/odometry/motion.h"

namespace satloc {
namespace odometry {

/** Parameters of the circular matching. */
struct MatchParams {
  int max_disparity_px = 128;             ///< Largest stereo disparity searched (px).
  double min_disparity_px = 0.1;          ///< Smallest accepted disparity after refinement (px).
  double epipolar_tolerance_px = 2.0;     ///< Largest row difference of a stereo match (px).
  double circle_tolerance_px = 1.5;       ///< The circle must close within this distance (px).
  double search_radius_px = 160.0;        ///< Temporal search half-window without a prediction (px).
  double predicted_search_radius_px = 32.0;  ///< Temporal half-window around a predicted position (px).
  int max_descriptor_distance = 1600;     ///< Largest SAD between matched descriptors (0..8160).
  int match_bucket_size_px = 48;          ///< Side of a match bucket on left(t-1) (px).
  int match_bucket_max = 3;               ///< Matches kept per bucket (the most similar).
  int refine_window_px = 11;              ///< Lucas-Kanade window for sub-pixel refinement (px, odd).
  double refine_max_shift_px = 1.5;       ///< Refinement moving a point farther drops the match (px).
  double row_check_window_px = 24.0;      ///< Row half-window of the rectification check (px).
};

/** An image pair at one instant with its features. */
struct StereoFrame {
  cv::Mat left;              ///< Rectified left image, CV_8UC1.
  cv::Mat right;             ///< Rectified right image, CV_8UC1.
  FeatureSet left_features;  ///< Features of the left image.
  FeatureSet right_features; ///< Features of the right image.
};

/** The output of circular matching. */
struct CircularMatches {
  std::vector<StereoMatch> matches;  ///< Refined, bucketed circular matches.
  int circles_closed = 0;            ///< Circles that closed, before bucketing and refinement.
};

/**
 * @brief Matches features in a circle over two stereo frames.
 * @param prediction  the predicted camera increment (t in t-1) used to centre the temporal
 *                    search windows, or nullptr to search around the same position.
 */
CircularMatches circular_match(const StereoFrame& prev, const StereoFrame& curr, const StereoCamera& camera,
                               const MatchParams& params, const Eigen::Isometry3d* prediction);

/**
 * @brief Absolute value of the median (signed) row difference of left -> right matches in a tall
 *        window: about 0 for a rectified pair, large for an unrectified one.
 * @return the median (px), or -1 when fewer than 10 matches were found.
 */
double median_row_disparity(const FeatureSet& left, const FeatureSet& right, const MatchParams& params);

}  // namespace odometry
}  // namespace satloc
