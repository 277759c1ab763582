#pragma once
/// @file
/// The road overlay of the paper (§5): each frame's top view, pasted at the vehicle pose
/// onto a canvas aligned with the satellite map at a finer resolution, keeping the lowest z
/// in each cell so that moving cars (which stand on the road) lose to the road seen before
/// or after them; then blended over the upsampled satellite image.
///
/// A frame's top view is its cloud projected straight down, points above the camera and
/// beyond a range dropped (DESIGN §6); at the canvas's 5 cm the points are pasted one by
/// one, lowest z winning, rather than first rasterized per frame, which would be the same
/// result with one more image per frame. The canvas is stored in tiles created on demand,
/// so its memory follows the driven corridor.

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "satloc/geo/grid_geometry.h"
#include "satloc/geo/local_frame.h"
#include "satloc/mapping/cloud_map.h"
#include "satloc/stereo/point_cloud.h"

namespace satloc::mapping {

/// The label of a canvas pixel whose point came without one.
constexpr uint8_t kNoLabel = 255;

/// How the overlay is built (config/cloud_mapper.yaml).
struct OverlayParams {
  /// Canvas m per pixel; the satellite's resolution must be an integer multiple of it.
  double resolution = 0.05;
  double max_range_m = 25.0;   ///< points farther from base_link (horizontal) are dropped (m)
  double max_height_m = 1.7;   ///< points higher above base_link are dropped (m; the camera height)
  double alpha = 1.0;          ///< opacity of the pasted pixels over the satellite image (0..1]
  double margin_m = 10.0;      ///< the rendered image is the corridor's bounding box plus this (m)
  /// Memory bound: at most this many 256 x 256 tiles (about 512 KB each); points that would
  /// need another tile are dropped and counted.
  size_t max_tiles = 3000;

  /// Throws MappingError naming the first bad field.
  void validate() const;
};

/// What one paste() did with its points.
struct OverlayCounts {
  size_t pasted = 0;        ///< became the lowest point of their pixel
  size_t higher = 0;        ///< fell on a pixel that already had a lower point
  size_t invalid = 0;       ///< NaN or infinite: skipped
  size_t out_of_range = 0;  ///< too far from or too high above base_link
  size_t outside = 0;       ///< outside the satellite map
  size_t dropped = 0;       ///< would have needed a tile beyond max_tiles
};

/// One canvas pixel: the lowest point's z (m, map), colour (B, G, R) and label.
struct OverlayPixel {
  float z;
  cv::Vec3b bgr;
  uint8_t label;
};
static_assert(sizeof(OverlayPixel) == 8, "the canvas stores one 8-byte OverlayPixel a pixel");

/// A rendered overlay and its placement on the map plane (row 0 north, like map bundles).
struct OverlayImage {
  cv::Mat bgr;                  ///< CV_8UC3
  cv::Mat known;                ///< CV_8UC1, 255 where a top view was pasted
  geo::GridGeometry grid;
};

class OverlayCanvas {
 public:
  /// The canvas covers `satellite` (the bundle's grid) at params.resolution. Throws
  /// MappingError on bad parameters or a resolution that does not divide the satellite's.
  OverlayCanvas(const geo::GridGeometry& satellite, const OverlayParams& params = OverlayParams());

  /// Pastes `cloud` placed by `map_T_cloud`, with the vehicle at `map_T_base` (for the range
  /// and height limits). `labels`, if given, has one label per point (e.g. the simulator's
  /// per-pixel labels); it is kept with the winning point. Throws MappingError on a
  /// non-finite pose or a label count that differs from the point count.
  OverlayCounts paste(const stereo::PointCloud& cloud, const Eigen::Isometry3d& map_T_cloud,
                      const Eigen::Isometry3d& map_T_base, const std::vector<uint8_t>* labels = nullptr);

  /// The full canvas grid (the satellite's extent at the canvas resolution).
  const geo::GridGeometry& grid() const { return grid_; }
  /// The pixel at canvas column, row, if a point was pasted there.
  std::optional<OverlayPixel> at(int col, int row) const;
  /// Calls `visit(col, row, pixel)` for every pasted pixel.
  void forEachKnown(const std::function<void(int, int, const OverlayPixel&)>& visit) const;
  size_t knownPixels() const { return known_; }
  size_t tiles() const { return tile_count_; }

  /// The corridor's bounding box plus the margin, clipped to the canvas (empty if nothing
  /// was pasted).
  cv::Rect corridor() const;
  /// Blends the pasted pixels (alpha) over `satellite_bgr` (CV_8UC3 of the satellite grid's
  /// size), upsampled bilinearly, inside `region` (canvas pixels; default the corridor).
  OverlayImage render(const cv::Mat& satellite_bgr, std::optional<cv::Rect> region = std::nullopt) const;

  void clear();

 private:
  static constexpr int kTileSide = 256;
  // One 8-byte record a pixel, so that a paste touches one cache line, not three.
  struct Tile {
    std::vector<OverlayPixel> px;
    Tile();
  };
  Tile* tileAt(int col, int row, bool create);
  const Tile* findTile(int col, int row) const;
  size_t tileIndex(int col, int row) const { return size_t(row / kTileSide) * tiles_x_ + col / kTileSide; }

  OverlayParams params_;
  geo::GridGeometry satellite_;
  geo::GridGeometry grid_;
  int factor_ = 1;
  // The canvas's tiles, row-major, null until a point falls in them: the canvas is the
  // satellite's extent, so a flat table of pointers (8 bytes per 12.8 x 12.8 m) indexes it.
  std::vector<std::unique_ptr<Tile>> tiles_;
  size_t tiles_x_ = 0, tile_count_ = 0;
  size_t known_ = 0;
  int min_col_ = 0, max_col_ = -1, min_row_ = 0, max_row_ = -1;
};

/// Writes `image` as PNG at `png_path`, with beside it a world file (same stem, .pgw: the
/// affine from pixel to map x, y) and a bundle YAML (same stem, .yaml: map_server-style
/// `satellite`, `resolution`, `origin`, and `geo_origin` if given), each atomically.
/// Throws MappingError naming the file.
void writeOverlay(const std::string& png_path, const OverlayImage& image,
                  const std::optional<geo::GeoPoint>& geo_origin = std::nullopt);

/// The same for `canvas` rendered over `satellite_bgr` inside `region` (canvas pixels;
/// default the corridor), strip_rows rows at a time, so that the memory stays one strip
/// however long the drive. Returns the written image's grid. Throws MappingError naming the
/// file (and on an empty region).
geo::GridGeometry writeOverlay(const std::string& png_path, const OverlayCanvas& canvas, const cv::Mat& satellite_bgr,
                               const std::optional<geo::GeoPoint>& geo_origin = std::nullopt,
                               std::optional<cv::Rect> region = std::nullopt, int strip_rows = 256);

}  // namespace satloc::mapping
