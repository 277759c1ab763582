#pragma once
/// @file
/// The stereo top view of the paper (Senlet & Elgammal 2011, §3): the frame's point cloud
/// projected straight down onto a vehicle-centred grid at the satellite map's metres per
/// pixel, points above the camera dropped, and the last K frames accumulated with the
/// visual-odometry poses so that newer observations weigh more.
///
/// Grid convention: the view is a raster laid on the base_link x-y plane exactly as a map
/// image is laid on the map plane (geo::GridGeometry): column c is base_link x (forward)
/// increasing to the right, row 0 is the largest y (the far left), and `grid.origin` is
/// the base_link (x, y) of the lower-left corner of the lower-left cell. So the view is
/// placed on the satellite map by the vehicle pose alone (rotate by yaw, translate).

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <deque>
#include <vector>

#include "satloc/geo/grid_geometry.h"
#include "satloc/maps/layers.h"
#include "satloc/stereo/point_cloud.h"

namespace satloc::topview {

/// How the top view is cut and accumulated (config/topview_builder.yaml).
struct TopViewParams {
  double resolution = 0.25;       ///< m per cell; must equal the map bundle's resolution
  double forward_m = 40.0;        ///< grid extent ahead of base_link (m)
  double behind_m = 10.0;         ///< grid extent behind base_link (m): accumulated road already passed
  double lateral_m = 20.0;        ///< total grid width, centred on base_link's x axis (m)
  double max_range_m = 40.0;      ///< points farther than this (horizontal distance) are dropped (m)
  double max_width_m = 10.0;      ///< points with |y| above this are dropped (m)
  double above_camera_margin_m = 0.0;  ///< points with z > camera height + margin are dropped (m)
  bool lowest_z = false;          ///< a cell takes the colour of its lowest point instead of the mean
  int frames = 10;                ///< K: the number of frames accumulated (1 = the frame alone)
  double decay = 0.7;             ///< weight factor per frame of age (newest 1, then decay, decay^2 ...)
  int min_points = 1;             ///< a frame's cell needs this many points to be known
};

/// Throws std::invalid_argument naming the field if a parameter is out of range.
void validate(const TopViewParams& params);

/// The cell grid of a top view (see the file comment for its placement in base_link).
geo::GridGeometry topViewGrid(const TopViewParams& params);

/// One frame's top view, reduced to its known cells in that frame's base_link. Each cell
/// keeps the centroid of its points (not the cell centre) so that re-rasterizing it at a
/// later pose keeps sub-cell accuracy.
struct FrameCells {
  std::vector<Eigen::Vector3f> xyz;  ///< centroid of the cell's points (m, base_link); z = lowest z if lowest_z
  std::vector<cv::Vec3f> bgr;        ///< mean colour (or the lowest point's), B, G, R 0-255
};

/// A rasterized top view.
struct TopView {
  geo::GridGeometry grid;  ///< cell placement in base_link
  cv::Mat bgr;             ///< CV_8UC3 colour; black where unknown
  cv::Mat grey;            ///< CV_8UC1 intensity (OpenCV's BGR to grey); 0 where unknown
  cv::Mat known;           ///< CV_8UC1: 255 where some point fell, 0 unknown
  cv::Mat features;        ///< CV_8UC1 thresholded features (255), empty until computed
  /// Share of known cells (0-1) in the box ahead of base_link: 0 <= x <= ahead_m, |y| <= half_width_m.
  double coverageAhead(double ahead_m, double half_width_m) const;
};

/// Counts of the points that frameCells() dropped, for diagnostics.
struct DropCounts {
  size_t invalid = 0;       ///< NaN or infinite coordinates
  size_t above_camera = 0;  ///< above camera height (+ margin)
  size_t out_of_range = 0;  ///< beyond max_range_m or max_width_m, or outside the grid
  size_t kept = 0;          ///< rasterized
};

/// Transforms `cloud` (left optical frame) into base_link by `base_T_optical`, drops NaNs,
/// points above the camera's height (the z of `base_T_optical`'s translation, plus the
/// margin) and beyond the range and width limits, and reduces the rest to their cells.
FrameCells frameCells(const stereo::PointCloud& cloud, const Eigen::Isometry3d& base_T_optical,
                      const TopViewParams& params, DropCounts* counts = nullptr);

/// Rasterizes weighted frames into one view in the current base_link. `current_T_frame[i]`
/// takes frame i's base_link into the current one and `weights[i]` > 0 is its weight; a
/// cell's colour is the weighted mean over the frames that saw it (with lowest_z, the
/// colour of the lowest observation). Features are not computed.
TopView rasterize(const std::vector<const FrameCells*>& frames,
                  const std::vector<Eigen::Isometry3d>& current_T_frame,
                  const std::vector<double>& weights, const TopViewParams& params);

/// Thresholds the view's grey intensities into `view->features` with the map layers' own
/// operator (maps::thresholdFeatures), inside the known cells, so that top-view and
/// satellite features are cut alike.
void computeFeatures(TopView* view, const maps::FeatureParams& params);

/// Accumulates the last K frames (TopViewParams::frames) with their odometry poses.
///
/// Weights favour newer frames: age a gets decay^a, which is the recursive alpha blend
/// view = alpha * new + (1 - alpha) * old with alpha = 1 - decay, but computed from the
/// kept frames' points so that no resampling blur builds up from frame to frame.
class TopViewAccumulator {
 public:
  /// @throws std::invalid_argument on bad parameters.
  explicit TopViewAccumulator(const TopViewParams& params);

  /// Adds a frame seen at `odom_T_base` (base_link in odom), forgetting the oldest beyond K.
  void add(FrameCells cells, const Eigen::Isometry3d& odom_T_base);

  /// The accumulated view in the newest frame's base_link (an empty-known view if no frame).
  TopView view() const;

  /// Forgets every frame (after a VO reset or a jump in time).
  void clear() { frames_.clear(); }

  size_t size() const { return frames_.size(); }
  const TopViewParams& params() const { return params_; }

 private:
  struct Frame {
    FrameCells cells;
    Eigen::Isometry3d odom_T_base;
  };
  TopViewParams params_;
  std::deque<Frame> frames_;
};

}  // namespace satloc::topview
