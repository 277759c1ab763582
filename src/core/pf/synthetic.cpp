#include "satloc/pf/synthetic.h"

#include <opencv2/imgproc.hpp>

#include <cmath>

namespace satloc::pf {
namespace {

cv::Point toPixel(const geo::GridGeometry& g, double x, double y) {
  const Eigen::Vector2d uv = g.mapToPixel(Eigen::Vector2d(x, y));
  return {static_cast<int>(std::lround(uv.x())), static_cast<int>(std::lround(uv.y()))};
}

// One straight road from a to b (map metres): its surface, edge lines and dashed centre line.
void drawRoad(SyntheticWorld* w, const SyntheticWorldParams& p, Eigen::Vector2d a, Eigen::Vector2d b, double phase) {
  const geo::GridGeometry& g = w->grid;
  const int width_px = std::max(1, static_cast<int>(std::lround(p.road_width_m / g.resolution)));
  cv::line(w->road, toPixel(g, a.x(), a.y()), toPixel(g, b.x(), b.y()), 255, width_px);
  const Eigen::Vector2d dir = (b - a).normalized(), side(-dir.y(), dir.x());
  const double edge = 0.5 * p.road_width_m - 0.3;
  for (double s : {-edge, edge}) {
    const Eigen::Vector2d a1 = a + s * side, b1 = b + s * side;
    cv::line(w->features, toPixel(g, a1.x(), a1.y()), toPixel(g, b1.x(), b1.y()), 255, 1);
  }
  const double length = (b - a).norm();
  for (double t = phase * 4.0 * p.dash_m; t + p.dash_m < length; t += 4.0 * p.dash_m) {
    const Eigen::Vector2d d0 = a + t * dir, d1 = a + (t + p.dash_m) * dir;
    cv::line(w->features, toPixel(g, d0.x(), d0.y()), toPixel(g, d1.x(), d1.y()), 255, 1);
  }
}

}  // namespace

SyntheticWorld makeSyntheticWorld(const SyntheticWorldParams& p) {
  SyntheticWorld w;
  w.grid.resolution = p.resolution;
  w.grid.width = static_cast<int>(std::lround(p.width_m / p.resolution));
  w.grid.height = static_cast<int>(std::lround(p.height_m / p.resolution));
  w.grid.origin = Eigen::Vector2d(-0.5 * p.width_m, -0.5 * p.height_m);
  w.road = cv::Mat::zeros(w.grid.height, w.grid.width, CV_8UC1);
  w.features = cv::Mat::zeros(w.grid.height, w.grid.width, CV_8UC1);
  std::mt19937_64 rng(p.seed);
  std::uniform_real_distribution<double> jitter(-0.15, 0.15), unit(0.0, 1.0);
  const double x0 = w.grid.origin.x(), y0 = w.grid.origin.y();
  for (int i = 0; i < p.roads_x; ++i) {
    w.road_x.push_back(x0 + p.width_m * ((i + 0.5) / p.roads_x + jitter(rng) / p.roads_x));
  }
  for (int i = 0; i < p.roads_y; ++i) {
    w.road_y.push_back(y0 + p.height_m * ((i + 0.5) / p.roads_y + jitter(rng) / p.roads_y));
  }
  // Each road's dashes start at a random phase, so that parallel roads differ.
  for (double x : w.road_x) drawRoad(&w, p, {x, y0}, {x, y0 + p.height_m}, unit(rng));
  for (double y : w.road_y) drawRoad(&w, p, {x0, y}, {x0 + p.width_m, y}, unit(rng));
  // Patches: small blobs and cracks at random road positions; they make places unique.
  const double road_length = p.roads_x * p.height_m + p.roads_y * p.width_m;
  const int patches = static_cast<int>(p.patches_per_100m * road_length / 100.0);
  const cv::Mat road_inner = w.road.clone();
  for (int k = 0; k < patches; ++k) {
    const bool vertical = unit(rng) * road_length < p.roads_x * p.height_m;
    const double along = unit(rng), across = (unit(rng) - 0.5) * (p.road_width_m - 1.5);
    const double x = vertical ? w.road_x[rng() % w.road_x.size()] + across : x0 + along * p.width_m;
    const double y = vertical ? y0 + along * p.height_m : w.road_y[rng() % w.road_y.size()] + across;
    const cv::Point c = toPixel(w.grid, x, y);
    if (unit(rng) < 0.5) {
      cv::circle(w.features, c, 1 + static_cast<int>(unit(rng) * 3), 255, cv::FILLED);
    } else {
      const double a = unit(rng) * 3.14159, len = (1.0 + 3.0 * unit(rng)) / p.resolution;
      const cv::Point d(static_cast<int>(len * std::cos(a)), static_cast<int>(len * std::sin(a)));
      cv::line(w.features, c - d / 2, c + d / 2, 255, 1);
    }
  }
  w.features &= road_inner;
  return w;
}

std::vector<Pose2> syntheticPoses(const SyntheticDrive& drive) {
  std::vector<Pose2> poses{drive.start};
  const double ds = drive.speed_mps / drive.rate_hz;
  Pose2 p = drive.start;
  for (const auto& [length, turn] : drive.legs) {
    const int steps = std::max(1, static_cast<int>(std::lround(length / ds)));
    const double dtheta = turn / steps, step_len = length / steps;
    for (int k = 0; k < steps; ++k) {
      // Midpoint heading: exact for an arc's chord direction.
      const double mid = p.theta + 0.5 * dtheta;
      const double chord = std::abs(dtheta) > 1e-12 ? 2.0 * step_len / dtheta * std::sin(0.5 * dtheta) : step_len;
      p.x += chord * std::cos(mid);
      p.y += chord * std::sin(mid);
      p.theta += dtheta;
      poses.push_back(p);
    }
  }
  return poses;
}

SyntheticDrive lDrive(const SyntheticWorld& world, double turn_radius_m) {
  SyntheticDrive d;
  const double ry = world.road_y.at(0), rx0 = world.road_x.at(0), rx1 = world.road_x.at(1);
  d.start = {rx0 + 10.0, ry, 0.0};
  const double north = world.road_y.size() > 1 ? world.road_y[1] - ry : 60.0;
  d.legs = {{rx1 - turn_radius_m - d.start.x, 0.0},
            {0.5 * 3.14159265358979 * turn_radius_m, 0.5 * 3.14159265358979},
            {north, 0.0}};
  return d;
}

std::vector<Eigen::Vector2f> syntheticTopView(const SyntheticWorld& world, const Pose2& pose,
                                              const TopViewParams& p, std::mt19937_64& rng) {
  const geo::GridGeometry& g = world.grid;
  const double reach = std::hypot(p.ahead_max_m, p.half_width_m) / g.resolution + 2.0;
  const Eigen::Vector2d c = g.mapToPixel(Eigen::Vector2d(pose.x, pose.y));
  const int c0 = std::max(0, static_cast<int>(c.x() - reach)), c1 = std::min(g.width - 1, static_cast<int>(c.x() + reach));
  const int r0 = std::max(0, static_cast<int>(c.y() - reach)), r1 = std::min(g.height - 1, static_cast<int>(c.y() + reach));
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, p.jitter_m);
  const double cs = std::cos(pose.theta), sn = std::sin(pose.theta);
  std::vector<Eigen::Vector2f> points;
  for (int r = r0; r <= r1; ++r) {
    const uint8_t* row = world.features.ptr<uint8_t>(r);
    for (int col = c0; col <= c1; ++col) {
      if (!row[col]) continue;
      const Eigen::Vector2d xy = g.pixelToMap(Eigen::Vector2d(col, r));
      const double dx = xy.x() - pose.x, dy = xy.y() - pose.y;
      const double bx = cs * dx + sn * dy, by = -sn * dx + cs * dy;
      if (bx < p.ahead_min_m || bx > p.ahead_max_m || std::abs(by) > p.half_width_m) continue;
      if (unit(rng) >= p.keep) continue;
      points.emplace_back(static_cast<float>(bx + normal(rng)), static_cast<float>(by + normal(rng)));
    }
  }
  const int extra = static_cast<int>(p.outliers * points.size());
  for (int k = 0; k < extra; ++k) {
    points.emplace_back(static_cast<float>(p.ahead_min_m + unit(rng) * (p.ahead_max_m - p.ahead_min_m)),
                        static_cast<float>((2.0 * unit(rng) - 1.0) * p.half_width_m));
  }
  return points;
}

OdometryStep syntheticStep(const Pose2& from, const Pose2& to, double dt, double dist_sigma_rel,
                           double dtheta_sigma_rad, double dtheta_bias_rad, std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  const double d = std::hypot(to.x - from.x, to.y - from.y);
  OdometryStep s;
  s.dt = dt;
  s.dd_obs = d * (1.0 + dist_sigma_rel * normal(rng));
  s.dtheta_obs = std::remainder(to.theta - from.theta, 2.0 * 3.14159265358979323846) + dtheta_bias_rad +
                 dtheta_sigma_rad * normal(rng);
  return s;
}

}  // namespace satloc::pf

#include "satloc/pf/localizer.h"

namespace satloc::pf {

SyntheticRun runSyntheticDrive(const SyntheticWorldParams& world_params, const LocalizerParams& params, bool global,
                               std::size_t count) {
  const SyntheticWorld world = makeSyntheticWorld(world_params);
  const std::vector<Pose2> truth = syntheticPoses(lDrive(world));
  LocalizerParams lp = params;
  lp.pf.seed = world_params.seed;
  Localizer loc(lp);
  loc.setMap(std::make_shared<const PfMap>(buildPfMap(world.grid, world.road, world.features, maps::LayerParams{})));
  std::mt19937_64 rng(world_params.seed);
  if (global) {
    loc.initGlobal(0.0, 10.0, count);
  } else {
    const Pose2 start{truth[0].x + 4.0, truth[0].y - 3.0, truth[0].theta + 0.08};
    loc.initKnown(0.0, start, Eigen::Vector3d(25.0, 25.0, 0.0076).asDiagonal(), 10.0, count);
  }
  Pose2 vo = truth[0];
  SyntheticRun r;
  for (std::size_t k = 1; k < truth.size(); ++k) {
    FrameInput in;
    in.stamp = 0.1 * static_cast<double>(k);
    in.step = syntheticStep(truth[k - 1], truth[k], 0.1, 0.02, 0.003, 0.003, rng);
    in.top_view = syntheticTopView(world, truth[k], TopViewParams{}, rng);
    loc.update(in);
    vo.theta += in.step.dtheta_obs;
    vo.x += in.step.dd_obs * std::cos(vo.theta);
    vo.y += in.step.dd_obs * std::sin(vo.theta);
    const Pose2 est = loc.online();
    r.online_err_m.push_back(std::hypot(est.x - truth[k].x, est.y - truth[k].y));
    r.online_heading_err_rad.push_back(std::abs(std::remainder(est.theta - truth[k].theta, 2.0 * 3.14159265358979)));
    r.recovery_particles += loc.filter().stats().recovery_particles;
  }
  r.vo_final_err_m = std::hypot(vo.x - truth.back().x, vo.y - truth.back().y);
  for (const auto& [stamp, pose] : loc.smoothedPath()) {
    const std::size_t k = static_cast<std::size_t>(std::lround(stamp * 10.0));
    if (k < truth.size()) r.smoothed_err_m.push_back(std::hypot(pose.x - truth[k].x, pose.y - truth[k].y));
  }
  r.final_count = loc.filter().particles().size();
  r.converged_after_frames = r.online_err_m.size();
  while (r.converged_after_frames > 0 && r.online_err_m[r.converged_after_frames - 1] < 5.0) --r.converged_after_frames;
  return r;
}

}  // namespace satloc::pf
