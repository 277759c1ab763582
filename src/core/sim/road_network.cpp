#include "satloc/sim/road_network.h"

#include <algorithm>
#include <cmath>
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
      cum.push_back(cum.back() + (road.points[i + 1] - road.points[i]).norm());
      segments_.push_back({static_cast<int>(r), static_cast<int>(i)});
    }
    cum_.push_back(std::move(cum));
    for (const auto& p : road.points) {
      min_ = min_.cwiseMin(p);
      max = max.cwiseMax(p);
    }
    max_half = std::max(max_half, 0.5 * road.width);
  }
  if (roads_.empty()) return;
  const double margin = max_half + reach_ + cell_;
  min_ -= Eigen::Vector2d(margin, margin);
  max += Eigen::Vector2d(margin, margin);
  nx_ = static_cast<int>(std::ceil((max.x() - min_.x()) / cell_));
  ny_ = static_cast<int>(std::ceil((max.y() - min_.y()) / cell_));
  grid_.assign(static_cast<size_t>(nx_) * ny_, {});
  // Each segment goes into every cell its expanded bounding box touches, so a query only
  // looks at its own cell.
  for (size_t k = 0; k < segments_.size(); ++k) {
    const Road& road = roads_[segments_[k].road];
    const Eigen::Vector2d& a = road.points[segments_[k].index];
    const Eigen::Vector2d& b = road.points[segments_[k].index + 1];
    const double grow = 0.5 * road.width + reach_;
    const int x0 = static_cast<int>((std::min(a.x(), b.x()) - grow - min_.x()) / cell_);
    const int x1 = static_cast<int>((std::max(a.x(), b.x()) + grow - min_.x()) / cell_);
    const int y0 = static_cast<int>((std::min(a.y(), b.y()) - grow - min_.y()) / cell_);
    const int y1 = static_cast<int>((std::max(a.y(), b.y()) + grow - min_.y()) / cell_);
    for (int y = std::max(0, y0); y <= std::min(ny_ - 1, y1); ++y)
      for (int x = std::max(0, x0); x <= std::min(nx_ - 1, x1); ++x)
        grid_[static_cast<size_t>(y) * nx_ + x].push_back(static_cast<int>(k));
  }
}

RoadHit RoadNetwork::nearest(double x, double y) const {
  RoadHit hit;
  if (roads_.empty()) return hit;
  const int cx = static_cast<int>(std::floor((x - min_.x()) / cell_));
  const int cy = static_cast<int>(std::floor((y - min_.y()) / cell_));
  if (cx < 0 || cy < 0 || cx >= nx_ || cy >= ny_) return hit;
  const Eigen::Vector2d p(x, y);
  // Best distance per road so that the second road (junction overlap) can be found.
  double best = 1e18;
  double best_edge = 1e18;  // distance beyond the asphalt edge, to rank roads of other widths
  int second = -1;
  double second_edge = 1e18;
  for (int k : grid_[static_cast<size_t>(cy) * nx_ + cx]) {
    const Segment& seg = segments_[k];
    const Road& road = roads_[seg.road];
    const Eigen::Vector2d& a = road.points[seg.index];
    const Eigen::Vector2d& b = road.points[seg.index + 1];
    const Eigen::Vector2d ab = b - a;
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const Eigen::Vector2d q = a + t * ab;
    const double dist = (p - q).norm();
    const double edge = dist - 0.5 * road.width;
    if (edge > reach_) continue;
    if (edge < best_edge) {
      if (hit.road >= 0 && hit.road != seg.road) {
        second = hit.road;
        second_edge = best_edge;
      }
      best_edge = edge;
      best = dist;
      hit.road = seg.road;
      const double cross = ab.x() * (p.y() - a.y()) - ab.y() * (p.x() - a.x());
      hit.offset = cross >= 0.0 ? dist : -dist;
      hit.s = cum_[seg.road][seg.index] + t * std::sqrt(len2);
    } else if (seg.road != hit.road && edge < second_edge) {
      second = seg.road;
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
