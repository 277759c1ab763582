#include "satloc/sim/road_network.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace satloc::sim {

RoadNetwork::RoadNetwork(std::vector<Road> roads, double reach_m)
    : roads_(std::move(roads)), reach_(reach_m) {
  min_ = Eigen::Vector2d(1e18, 1e18);
  Eigen::Vector2d max(-1e18, -1e18);
  double max_half = 0.0;
  for (size_t r = 0; r < roads_.size(); ++r) {
    const Road& road = roads_[r];
    if (road.points.size() < 2)
      throw std::invalid_argument("road " + std::to_string(r) + " has fewer than 2 points");
    if (!(road.width > 0.0))
      throw std::invalid_argument("road " + std::to_string(r) + " has a non-positive width");
    std::vector<double> cum(1, 0.0);
    for (size_t i = 0; i + 1 < road.points.size(); ++i) {
      const Eigen::Vector2d ab = road.points[i + 1] - road.points[i];
      const double len2 = ab.squaredNorm();
      const Eigen::Vector2d& a = road.points[i];
      const Eigen::Vector2d& b = road.points[i + 1];
      const double lim = 0.5 * road.width + reach_;
      segments_.push_back({a.x(), a.y(), ab.x(), ab.y(), len2, std::sqrt(len2), cum.back(), 0.5 * road.width,
                           std::min(a.x(), b.x()), std::max(a.x(), b.x()), std::min(a.y(), b.y()),
                           std::max(a.y(), b.y()), lim * lim * (1.0 + 1e-9), static_cast<int>(r)});
      cum.push_back(cum.back() + ab.norm());
    }
    cum_.push_back(std::move(cum));
    const double lane_w = road.width / std::max(1, road.lanes);
    lanes_.push_back({lane_w, 1.0 / lane_w});
    for (const auto& p : road.points) {
      min_ = min_.cwiseMin(p);
      max = max.cwiseMax(p);
    }
    max_half = std::max(max_half, 0.5 * road.width);
  }
  if (roads_.empty()) return;
  const double margin = max_half + reach_ + 4.0;
  min_ -= Eigen::Vector2d(margin, margin);
  max += Eigen::Vector2d(margin, margin);
  // 1 m cells (a query then scans the one to three segments that can decide it), coarser
  // where the network is so large that the index would pass 4 million cells.
  cell_ = 1.0;
  while ((max.x() - min_.x()) * (max.y() - min_.y()) > 4e6 * cell_ * cell_) cell_ *= 2.0;
  inv_cell_ = 1.0 / cell_;
  nx_ = static_cast<int>(std::ceil((max.x() - min_.x()) / cell_));
  ny_ = static_cast<int>(std::ceil((max.y() - min_.y()) / cell_));
  build_index();
}

namespace {

/// Distance from (px, py) to the segment from (ax, ay) along (dx, dy) of squared length
/// len2 (the arithmetic of RoadNetwork::nearest()).
double segment_distance(double ax, double ay, double dx, double dy, double len2, double px, double py) {
  const double qx = px - ax, qy = py - ay;
  const double dot = qx * dx + qy * dy;
  const double t = len2 > 0.0 && dot > 0.0 ? (dot >= len2 ? 1.0 : dot / len2) : 0.0;
  const double ex = px - (ax + t * dx), ey = py - (ay + t * dy);
  return std::sqrt(ex * ex + ey * ey);
}

}  // namespace

void RoadNetwork::build_index() {
  // A segment is listed in a cell only if it can decide a query there: be the nearest
  // (its smallest edge distance over the cell is not above the largest one of the best
  // segment for the cell), or have asphalt in the cell where another road's segment can
  // be the nearest (a second road at a junction), and lie within reach. Over a square cell the distance to a segment is largest at a corner
  // (it is convex) and at least the distance from the centre minus the half diagonal.
  // The margin is far above rounding: a segment left out is beaten by another at every
  // point of the cell, so queries give what the scan of all segments gives.
  constexpr double kMargin = 1e-6;
  const size_t cells = static_cast<size_t>(nx_) * ny_;
  const double half_diagonal = cell_ * std::sqrt(0.5);
  auto cell_box = [&](const Segment& g, int* x0, int* x1, int* y0, int* y1) {
    const double grow = g.half + reach_;
    *x0 = std::max(0, static_cast<int>((g.x0 - grow - min_.x()) / cell_));
    *x1 = std::min(nx_ - 1, static_cast<int>((g.x1 + grow - min_.x()) / cell_));
    *y0 = std::max(0, static_cast<int>((g.y0 - grow - min_.y()) / cell_));
    *y1 = std::min(ny_ - 1, static_cast<int>((g.y1 + grow - min_.y()) / cell_));
  };
  std::vector<double> best_worst(cells, std::numeric_limits<double>::infinity());
  for (const Segment& g : segments_) {
    int x0, x1, y0, y1;
    cell_box(g, &x0, &x1, &y0, &y1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double cx = min_.x() + x * cell_, cy = min_.y() + y * cell_;
        double worst = 0.0;
        for (int k = 0; k < 4; ++k)
          worst = std::max(worst, segment_distance(g.ax, g.ay, g.dx, g.dy, g.len2, cx + (k & 1) * cell_,
                                                   cy + (k >> 1) * cell_));
        double& b = best_worst[static_cast<size_t>(y) * nx_ + x];
        b = std::min(b, worst - g.half);
      }
  }
  // Every (segment, cell) within reach, with the segment's least edge distance over the
  // cell and whether it can be the nearest there.
  auto visit = [&](auto&& fn) {
    for (size_t k = 0; k < segments_.size(); ++k) {
      const Segment& g = segments_[k];
      int x0, x1, y0, y1;
      cell_box(g, &x0, &x1, &y0, &y1);
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          const size_t c = static_cast<size_t>(y) * nx_ + x;
          const double centre = segment_distance(g.ax, g.ay, g.dx, g.dy, g.len2, min_.x() + (x + 0.5) * cell_,
                                                 min_.y() + (y + 0.5) * cell_);
          const double least = std::max(0.0, centre - half_diagonal) - g.half;
          if (least > reach_ + kMargin) continue;
          fn(k, c, least <= best_worst[c] + kMargin, least <= kMargin);
        }
    }
  };
  // The road of the segments that can be the nearest in each cell (-1: none, -2: more
  // than one road). A segment kept only for its asphalt in the cell matters as a second
  // road, so only where a segment of another road can be the nearest: the other
  // segments of the only road that can be nearest are never the nearest nor the second.
  std::vector<int> nearest_road(cells, -1);
  visit([&](size_t k, size_t c, bool can_be_nearest, bool) {
    if (!can_be_nearest) return;
    int& r = nearest_road[c];
    const int road = segments_[k].road;
    r = r == -1 || r == road ? road : -2;
  });
  auto listed = [&](size_t k, size_t c, bool can_be_nearest, bool asphalt) {
    return can_be_nearest || (asphalt && nearest_road[c] != segments_[k].road);
  };
  // Count per cell, then fill (one flat array, segments in index order).
  cell_start_.assign(cells + 1, 0);
  visit([&](size_t k, size_t c, bool can_be_nearest, bool asphalt) {
    if (listed(k, c, can_be_nearest, asphalt)) ++cell_start_[c + 1];
  });
  for (size_t c = 1; c < cell_start_.size(); ++c) cell_start_[c] += cell_start_[c - 1];
  std::vector<int> fill(cell_start_.begin(), cell_start_.end() - 1);
  cell_segments_.resize(static_cast<size_t>(cell_start_.back()));
  visit([&](size_t k, size_t c, bool can_be_nearest, bool asphalt) {
    if (listed(k, c, can_be_nearest, asphalt)) cell_segments_[static_cast<size_t>(fill[c]++)] = static_cast<int>(k);
  });
}

RoadHit RoadNetwork::nearest(double x, double y) const {
  RoadHit hit;
  if (roads_.empty()) return hit;
  // (cell_ is a power of two: the product by its reciprocal is the quotient.)
  const double inv_cell = inv_cell_;
  const int cx = static_cast<int>(std::floor((x - min_.x()) * inv_cell));
  const int cy = static_cast<int>(std::floor((y - min_.y()) * inv_cell));
  if (cx < 0 || cy < 0 || cx >= nx_ || cy >= ny_) return hit;
  // Best distance per road so that the second road (junction overlap) can be found.
  double best = 1e18;
  double best_edge = 1e18;  // distance beyond the asphalt edge, to rank roads of other widths
  int second = -1;
  double second_edge = 1e18;
  const size_t c = static_cast<size_t>(cy) * nx_ + cx;
  for (int i = cell_start_[c]; i < cell_start_[c + 1]; ++i) {
    const Segment& g = segments_[static_cast<size_t>(cell_segments_[i])];
    // Skip, without a division or a square root, a segment whose bounding box is already
    // beyond reach (the exact test below would reject it too).
    const double bx = std::max(std::max(g.x0 - x, x - g.x1), 0.0), by = std::max(std::max(g.y0 - y, y - g.y1), 0.0);
    if (bx * bx + by * by > g.reach2) continue;
    const double px = x - g.ax, py = y - g.ay;
    // clamp(dot / len2, 0, 1) without the division where the clamp decides (the same t:
    // the division is monotonic), which is most candidates: the neighbours of the
    // nearest segment along its road.
    const double dot = px * g.dx + py * g.dy;
    const double t = g.len2 > 0.0 && dot > 0.0 ? (dot >= g.len2 ? 1.0 : dot / g.len2) : 0.0;
    const double ex = x - (g.ax + t * g.dx), ey = y - (g.ay + t * g.dy);
    const double d2 = ex * ex + ey * ey;
    // Once a road is found, a segment farther than its half width plus max(best edge
    // distance, 0) can neither be the nearest nor a second road covering the point (only
    // a second one on its asphalt, edge < 0, counts): skip its square root. The margin
    // is far above rounding, so the result is that of the full test.
    if (hit.road >= 0) {
      const double limit = g.half + std::max(best_edge, 0.0);
      if (d2 > limit * limit * (1.0 + 1e-9)) continue;
    }
    const double dist = std::sqrt(d2);
    const double edge = dist - g.half;
    if (edge > reach_) continue;
    if (edge < best_edge) {
      if (hit.road >= 0 && hit.road != g.road) {
        second = hit.road;
        second_edge = best_edge;
      }
      best_edge = edge;
      best = dist;
      hit.road = g.road;
      const double cross = g.dx * py - g.dy * px;
      hit.offset = cross >= 0.0 ? dist : -dist;
      hit.s = g.s0 + t * g.len;
    } else if (g.road != hit.road && edge < second_edge) {
      second = g.road;
      second_edge = edge;
    }
  }
  hit.distance = best;
  hit.second_road = (second >= 0 && second_edge < 0.0) ? second : -1;
  return hit;
}

bool RoadNetwork::on_road(double x, double y) const {
  const RoadHit hit = nearest(x, y);
  return hit.road >= 0 && hit.distance < 0.5 * roads_[hit.road].width;
}

}  // namespace satloc::sim
