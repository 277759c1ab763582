#pragma once
/// @file
/// The simulator's road network: centre-line polylines with a width and a marking style,
/// and a fast nearest-road query (lateral offset and arc length) on a uniform grid.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace satloc::sim {

/// How the road side looks.
enum class RoadSide : int {
  kShoulder = 0,  ///< rural: gravel shoulder, then grass
  kCurb = 1,      ///< village/urban: curb and sidewalk
};

/// A stretch of a road whose markings differ from the road's own: another capture of the
/// world (the satellite image) saw them before a repaint or before they were painted.
struct PaintChange {
  double s0 = 0.0, s1 = 0.0;  ///< arc-length interval [s0, s1), metres
  double dash_shift = 0.0;    ///< metres added to the arc length of the dash pattern (>= 0)
  bool removed = false;       ///< no paint at all in the stretch
};

/// A resurfaced patch of asphalt: another grey level over an arc-length interval and a
/// band of lateral offsets.
struct Resurfacing {
  double s0 = 0.0, s1 = 0.0;  ///< arc-length interval, metres
  double lo = 0.0, hi = 0.0;  ///< signed lateral offsets (left of travel positive), metres
  float tone = 1.f;           ///< multiplies the asphalt's grey level
};

/// One road between two junctions (or dead ends).
struct Road {
  std::vector<Eigen::Vector2d> points;  ///< centre line in map, metres (>= 2 points)
  double width = 7.0;                   ///< asphalt width, metres
  int lanes = 2;                        ///< lane count (both directions)
  RoadSide side = RoadSide::kShoulder;
  double sidewalk_m = 0.0;    ///< sidewalk width beyond the curb (kCurb only)
  double shoulder_m = 1.0;    ///< gravel shoulder width (kShoulder only)
  bool centre_line = true;    ///< painted centre line
  bool centre_dashed = true;  ///< dashed (true) or solid centre line
  bool edge_lines = false;    ///< solid edge lines
  bool crosswalk_start = false;  ///< zebra crossing + stop line at the first point
  bool crosswalk_end = false;    ///< zebra crossing + stop line at the last point
  double clear_start = 0.0;      ///< metres from the first point where the crosswalk begins
  double clear_end = 0.0;        ///< metres from the last point where the crosswalk begins
  float paint_wear = 0.3f;       ///< 0 = fresh paint, 1 = almost gone
  uint32_t seed = 0;
  std::vector<PaintChange> paint_changes;  ///< stretches of other markings (none: the road's own)
  std::vector<Resurfacing> resurfaced;     ///< patches of another asphalt tone (none: the road's own)
};

/// Result of a nearest-road query.
struct RoadHit {
  int road = -1;          ///< index of the nearest road, -1 if none within reach
  double offset = 0.0;    ///< signed lateral offset from the centre line (left of travel positive)
  double s = 0.0;         ///< arc length along the road of the closest point, metres
  double distance = 1e9;  ///< |offset| (distance to the centre line)
  int second_road = -1;   ///< nearest other road whose asphalt also covers the point, or -1
};

/// The roads of a world with a uniform-grid index of their segments.
class RoadNetwork {
 public:
  /// @param roads centre lines; throws std::invalid_argument on a road with < 2 points
  ///        or a non-positive width.
  /// @param reach_m how far from the asphalt edge queries still report a road (for
  ///        shoulders and sidewalks).
  explicit RoadNetwork(std::vector<Road> roads, double reach_m = 8.0);

  /// Nearest road centre line to (x, y), within width/2 + reach of it.
  RoadHit nearest(double x, double y) const;

  /// True when (x, y) lies on the asphalt of any road.
  bool on_road(double x, double y) const;

  const std::vector<Road>& roads() const { return roads_; }
  /// Arc length of each road.
  double length(int road) const { return cum_[road].back(); }
  /// Width of one lane of a road (width / lanes, at least one lane) and its reciprocal,
  /// computed once: the road texture needs both at every asphalt sample.
  double lane_width(int road) const { return lanes_[road].width; }
  double inverse_lane_width(int road) const { return lanes_[road].inverse; }

 private:
  /// A centre-line segment with what a query needs, stored contiguously.
  struct Segment {
    double ax, ay;     ///< start point
    double dx, dy;     ///< end point minus start point
    double len2, len;  ///< squared length and length
    double s0;         ///< arc length of the road at the start point
    double half;       ///< half the road's width
    double x0, x1, y0, y1;  ///< bounding box
    double reach2;     ///< (half + reach)^2 with a margin for rounding: farther never counts
    int road;
  };
  /// Lists in each cell the segments that can decide a query there (see the .cpp).
  void build_index();

  std::vector<Road> roads_;
  std::vector<std::vector<double>> cum_;  ///< cumulative arc length per road point
  struct Lane {
    double width, inverse;
  };
  std::vector<Lane> lanes_;  ///< per road
  double cell_ = 1.0;  ///< index cell side, metres
  double inv_cell_ = 1.0;  ///< 1 / cell_ (a division at the head of every query otherwise)
  double reach_;
  Eigen::Vector2d min_;
  int nx_ = 0, ny_ = 0;
  std::vector<int> cell_start_;  ///< segments of cell c: cell_segments_[cell_start_[c] .. cell_start_[c + 1])
  std::vector<int> cell_segments_;
  std::vector<Segment> segments_;
};

}  // namespace satloc::sim
