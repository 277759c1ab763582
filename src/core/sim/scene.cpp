#include "satloc/sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "satloc/sim/noise.h"

namespace satloc::sim {

using Eigen::Vector3d;
using Eigen::Vector3f;

namespace {

Lighting sun_at(double azimuth_rad, double elevation_rad) {
  Lighting l;
  l.sun_azimuth_rad = azimuth_rad;
  l.sun_elevation_rad = elevation_rad;
  return l;
}

}  // namespace

Scene::Scene(RoadNetwork roads, Terrain terrain, std::vector<Primitive> statics, uint32_t seed,
             double sun_azimuth_rad, double sun_elevation_rad)
    : Scene(std::move(roads), terrain, std::move(statics), seed, sun_at(sun_azimuth_rad, sun_elevation_rad)) {}

Scene::Scene(RoadNetwork roads, Terrain terrain, std::vector<Primitive> statics, uint32_t seed,
             const Lighting& lighting)
    : roads_(std::move(roads)), terrain_(terrain), statics_(std::move(statics)), seed_(seed), lighting_(lighting) {
  if (!(lighting.sun_elevation_rad > 0.0 && lighting.sun_elevation_rad <= M_PI / 2 + 1e-12))
    throw std::invalid_argument("Scene: the sun's elevation must be in (0, 90] degrees");
  if (!(lighting.ambient >= 0.0)) throw std::invalid_argument("Scene: the ambient light must be >= 0");
  sun_ = lighting.sun_direction();
  if (lighting.shadows) casters_ = ShadowCasters(statics_, terrain_, sun_);
  if (statics_.empty()) return;
  Eigen::Vector2d lo(1e18, 1e18), hi(-1e18, -1e18);
  for (const auto& p : statics_) {
    lo = lo.cwiseMin(p.centre.head<2>());
    hi = hi.cwiseMax(p.centre.head<2>());
  }
  min_ = lo - Eigen::Vector2d(cell_, cell_);
  nx_ = static_cast<int>((hi.x() - min_.x()) / cell_) + 2;
  ny_ = static_cast<int>((hi.y() - min_.y()) / cell_) + 2;
  grid_.assign(static_cast<size_t>(nx_) * ny_, {});
  for (size_t i = 0; i < statics_.size(); ++i) {
    const Primitive& p = statics_[i];
    const double r = horizontal_radius(p);
    const int x0 = std::max(0, static_cast<int>((p.centre.x() - r - min_.x()) / cell_));
    const int x1 = std::min(nx_ - 1, static_cast<int>((p.centre.x() + r - min_.x()) / cell_));
    const int y0 = std::max(0, static_cast<int>((p.centre.y() - r - min_.y()) / cell_));
    const int y1 = std::min(ny_ - 1, static_cast<int>((p.centre.y() + r - min_.y()) / cell_));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) grid_[static_cast<size_t>(y) * nx_ + x].push_back(static_cast<int>(i));
  }
}

void Scene::set_albedo_map(const cv::Mat& linear_rgb, const cv::Mat& valid, double x0, double y0,
                           double resolution) {
  CV_Assert(linear_rgb.type() == CV_32FC3 && valid.type() == CV_8U && valid.size() == linear_rgb.size());
  albedo_map_ = linear_rgb.clone();
  albedo_valid_ = valid.clone();
  map_x0_ = x0;
  map_y0_ = y0;
  map_res_ = resolution;
}

SurfaceSample Scene::ground(double x, double y, double footprint) const {
  SurfaceSample s = ground_albedo(roads_, x, y, footprint, seed_);
  drape(x, y, footprint, &s);
  return s;
}

void Scene::ground_batch(int n, const double* x, const double* y, const double* footprint,
                         SurfaceSample* out) const {
  ground_albedo_batch(roads_, n, x, y, footprint, seed_, out);
  if (albedo_map_.empty()) return;
  for (int i = 0; i < n; ++i) drape(x[i], y[i], footprint[i], &out[i]);
}

void Scene::drape(double x, double y, double footprint, SurfaceSample* s) const {
  if (albedo_map_.empty()) return;
  // Bilinear lookup at continuous pixel coordinates (pixel centres at integer + 0.5).
  const double u = (x - map_x0_) / map_res_ - 0.5;
  const double v = (albedo_map_.rows - (y - map_y0_) / map_res_) - 0.5;
  const int c0 = static_cast<int>(std::floor(u)), r0 = static_cast<int>(std::floor(v));
  if (c0 < 0 || r0 < 0 || c0 + 1 >= albedo_map_.cols || r0 + 1 >= albedo_map_.rows) return;
  if (!albedo_valid_.at<uint8_t>(r0, c0) || !albedo_valid_.at<uint8_t>(r0 + 1, c0 + 1)) return;
  const float fu = static_cast<float>(u - c0), fv = static_cast<float>(v - r0);
  auto px = [&](int r, int c) {
    const cv::Vec3f& p = albedo_map_.at<cv::Vec3f>(r, c);
    return Vector3f(p[0], p[1], p[2]);
  };
  const Vector3f base = (px(r0, c0) * (1 - fu) + px(r0, c0 + 1) * fu) * (1 - fv) +
                        (px(r0 + 1, c0) * (1 - fu) + px(r0 + 1, c0 + 1) * fu) * fv;
  // The photo has no detail below its pixel: add grain, grit and stones finer than it,
  // so that stereo and feature detectors have the texture a real road has up close.
  float bright = 0.f;
  const float grit = speckles(x, y, 0.025, 0.5, footprint, seed_ + 201u, &bright);
  const float grain = 0.6f * fbm(x, y, map_res_, 4, footprint, seed_ + 202u);
  s->albedo = base * (1.0f + grain) * (1.0f + grit * (1.4f * bright - 0.6f));
}

void Scene::statics_near(double x, double y, double r, std::vector<int>* out) const {
  out->clear();
  if (grid_.empty()) return;
  const int x0 = std::max(0, static_cast<int>(std::floor((x - r - min_.x()) / cell_)));
  const int x1 = std::min(nx_ - 1, static_cast<int>(std::floor((x + r - min_.x()) / cell_)));
  const int y0 = std::max(0, static_cast<int>(std::floor((y - r - min_.y()) / cell_)));
  const int y1 = std::min(ny_ - 1, static_cast<int>(std::floor((y + r - min_.y()) / cell_)));
  for (int cy = y0; cy <= y1; ++cy)
    for (int cx = x0; cx <= x1; ++cx)
      for (int i : grid_[static_cast<size_t>(cy) * nx_ + cx]) out->push_back(i);
  std::sort(out->begin(), out->end());
  out->erase(std::unique(out->begin(), out->end()), out->end());
}

}  // namespace satloc::sim
