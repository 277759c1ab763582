#include "satloc/sim/renderer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <opencv2/core/utility.hpp>

#include "satloc/sim/noise.h"

namespace satloc::sim {

using Eigen::Vector3d;
using Eigen::Vector3f;

Scene::Scene(RoadNetwork roads, Terrain terrain, std::vector<Primitive> statics, uint32_t seed,
             double sun_azimuth_rad, double sun_elevation_rad)
    : roads_(std::move(roads)), terrain_(terrain), statics_(std::move(statics)), seed_(seed) {
  sun_ = Vector3d(std::cos(sun_elevation_rad) * std::cos(sun_azimuth_rad),
                  std::cos(sun_elevation_rad) * std::sin(sun_azimuth_rad), std::sin(sun_elevation_rad));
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
  if (albedo_map_.empty()) return s;
  // Bilinear lookup at continuous pixel coordinates (pixel centres at integer + 0.5).
  const double u = (x - map_x0_) / map_res_ - 0.5;
  const double v = (albedo_map_.rows - (y - map_y0_) / map_res_) - 0.5;
  const int c0 = static_cast<int>(std::floor(u)), r0 = static_cast<int>(std::floor(v));
  if (c0 < 0 || r0 < 0 || c0 + 1 >= albedo_map_.cols || r0 + 1 >= albedo_map_.rows) return s;
  if (!albedo_valid_.at<uint8_t>(r0, c0) || !albedo_valid_.at<uint8_t>(r0 + 1, c0 + 1)) return s;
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
  s.albedo = base * (1.0f + grain) * (1.0f + grit * (1.4f * bright - 0.6f));
  return s;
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

namespace {

/// Sun plus sky light; the sky term is weaker on faces turned away from the zenith.
Vector3f shade(const Vector3f& albedo, const Vector3d& n, const Vector3d& sun) {
  const double direct = std::max(0.0, n.dot(sun));
  const double sky = 0.42 * (0.75 + 0.25 * n.z());
  return albedo * static_cast<float>(sky + 0.78 * direct);
}

Vector3f sky_colour(const Vector3d& dir_unit, uint32_t seed) {
  const float up = static_cast<float>(std::clamp(dir_unit.z(), 0.0, 1.0));
  const Vector3f horizon(0.78f, 0.82f, 0.88f), zenith(0.22f, 0.36f, 0.68f);
  Vector3f c = horizon + (zenith - horizon) * std::sqrt(up);
  // Clouds on a virtual plane: texture without parallax (they are at infinity anyway).
  if (dir_unit.z() > 0.01) {
    const double k = 1.0 / dir_unit.z();
    const float cloud = std::clamp(2.0f * (value_noise(dir_unit.x() * k, dir_unit.y() * k, 1.2, seed + 91u) +
                                           0.5f * value_noise(dir_unit.x() * k, dir_unit.y() * k, 0.4, seed + 92u)) -
                                       1.6f,
                                   0.0f, 1.0f);
    c = c + (Vector3f(0.95f, 0.95f, 0.95f) - c) * cloud;
  }
  return c;
}

/// Ray against the terrain: the exact plane for flat worlds, Newton's method on hills
/// (the hills are smooth and gentle, so it converges in a few steps from the plane hit).
/// Also returns the terrain gradient at the hit, for the surface normal.
bool ground_hit(const Terrain& terrain, const Vector3d& o, const Vector3d& d, double t_max, double* t,
                Eigen::Vector2d* g, double t_guess) {
  if (terrain.flat()) {
    g->setZero();
    if (d.z() >= -1e-12) return false;
    *t = -o.z() / d.z();
    return *t > 0.0 && *t < t_max;
  }
  if (d.z() >= -1e-9) return false;  // an upward ray passes over gentle hills
  // Start from the neighbouring pixel's hit when there is one (1-2 steps instead of 3-5).
  double tt = t_guess;
  if (!(tt > 0.0)) {
    Eigen::Vector2d g0;
    tt = (terrain.height_gradient(o.x(), o.y(), &g0) - o.z()) / d.z();
  }
  for (int it = 0; it < 12; ++it) {
    const Vector3d p = o + tt * d;
    const double f = p.z() - terrain.height_gradient(p.x(), p.y(), g);
    if (std::abs(f) < 1e-6) {
      *t = tt;
      return tt < t_max;
    }
    const double df = d.z() - g->dot(d.head<2>());
    if (df > -1e-9) return false;
    tt -= f / df;
    if (tt <= 0.0 || tt > 4.0 * t_max) return false;
  }
  return false;
}

struct Culled {
  const Primitive* p;
  int u0, u1, v0, v1;
};

struct Hit {
  double t = std::numeric_limits<double>::infinity();
  uint8_t label = kLabelSky;
  Vector3f colour{0, 0, 0};
};

/// One ray through the scene. `pixel_angle` (radians per pixel) sets the texture filter.
Hit trace(const Scene& scene, const std::vector<Culled>& objects, int u, const Vector3d& o, const Vector3d& d,
          double pixel_angle, const RenderSettings& settings, bool colour, double* t_ground) {
  Hit hit;
  double tg = 0.0;
  Eigen::Vector2d g;
  const bool on_ground = ground_hit(scene.terrain(), o, d, settings.max_range, &tg, &g, *t_ground);
  *t_ground = on_ground ? tg : -1.0;
  double best = on_ground ? tg : settings.max_range;
  const Primitive* obj = nullptr;
  Vector3d obj_n;
  for (const Culled& c : objects) {
    if (u < c.u0 || u > c.u1) continue;
    double t;
    Vector3d n;
    if (intersect(*c.p, o, d, 1e-3, best, &t, &n)) {
      best = t;
      obj = c.p;
      obj_n = n;
    }
  }
  if (!obj && !on_ground) {
    if (colour) hit.colour = sky_colour(d.normalized(), scene.seed());
    return hit;
  }
  hit.t = best;
  const Vector3d x = o + best * d;
  const double dist = best * d.norm();
  Vector3d n;
  Vector3f albedo;
  if (obj) {
    n = obj_n;
    hit.label = obj->label;
    if (!colour) return hit;
    const double cosine = std::max(0.05, std::abs(n.dot(d)) / d.norm());
    albedo = primitive_albedo(*obj, x, n, dist * pixel_angle / std::sqrt(cosine));
  } else {
    n = Vector3d(-g.x(), -g.y(), 1.0).normalized();
    const double cosine = std::max(0.02, std::abs(n.dot(d)) / d.norm());
    // Geometric mean of the across and along (foreshortened) footprints.
    const SurfaceSample s = scene.ground(x.x(), x.y(), dist * pixel_angle / std::sqrt(cosine));
    hit.label = s.label;
    if (!colour) return hit;
    albedo = s.albedo;
  }
  Vector3f c = shade(albedo, n, scene.sun());
  const float haze = static_cast<float>(1.0 - std::exp(-dist / settings.haze_m));
  c = c + (Vector3f(0.70f, 0.74f, 0.80f) - c) * haze;
  hit.colour = c;
  return hit;
}

std::vector<Culled> cull(const Scene& scene, const std::vector<Primitive>& dynamic, const CameraModel& cam,
                         const Eigen::Isometry3d& map_T_optical, double range) {
  const Eigen::Isometry3d optical_T_map = map_T_optical.inverse();
  std::vector<int> near;
  const Vector3d o = map_T_optical.translation();
  scene.statics_near(o.x(), o.y(), range, &near);
  std::vector<const Primitive*> all;
  for (int i : near) all.push_back(&scene.statics()[i]);
  for (const auto& p : dynamic) all.push_back(&p);
  std::vector<Culled> out;
  for (const Primitive* p : all) {
    const double r = horizontal_radius(*p);
    // Project the box's corners in front of the near plane, and where its edges cross
    // that plane: for a box straddling the camera this is the exact image extent of
    // its visible part (the full image would make every pixel test it).
    constexpr double kNear = 0.05;
    Vector3d q[8];
    double zmax = -1e18, umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
    for (int k = 0; k < 8; ++k) {
      const Vector3d corner = p->centre + Vector3d((k & 1) ? r : -r, (k & 2) ? r : -r, (k & 4) ? p->half.z() : -p->half.z());
      q[k] = optical_T_map * corner;
      zmax = std::max(zmax, q[k].z());
    }
    if (zmax < kNear) continue;
    auto extend = [&](const Vector3d& a) {
      const double u = cam.fx * a.x() / a.z() + cam.cx, v = cam.fy * a.y() / a.z() + cam.cy;
      umin = std::min(umin, u);
      umax = std::max(umax, u);
      vmin = std::min(vmin, v);
      vmax = std::max(vmax, v);
    };
    for (int k = 0; k < 8; ++k) {
      if (q[k].z() >= kNear) extend(q[k]);
      for (int bit = 1; bit < 8; bit <<= 1) {  // the three edges from corner k to higher corners
        const int j = k | bit;
        if (j == k) continue;
        const double za = q[k].z(), zb = q[j].z();
        if ((za < kNear) != (zb < kNear)) extend(q[k] + (q[j] - q[k]) * ((kNear - za) / (zb - za)));
      }
    }
    Culled c{p, 0, 0, 0, 0};
    c.u0 = std::max(0, static_cast<int>(std::floor(umin)) - 1);
    c.u1 = std::min(cam.width - 1, static_cast<int>(std::ceil(umax)) + 1);
    c.v0 = std::max(0, static_cast<int>(std::floor(vmin)) - 1);
    c.v1 = std::min(cam.height - 1, static_cast<int>(std::ceil(vmax)) + 1);
    if (c.u0 > c.u1 || c.v0 > c.v1) continue;
    out.push_back(c);
  }
  return out;
}

/// Linear [0, 1] -> 8-bit with a 2.2 gamma, by table (std::pow per channel is slow).
struct GammaTable {
  std::array<float, 4097> v;
  GammaTable() {
    for (size_t i = 0; i < v.size(); ++i) v[i] = 255.0f * std::pow(static_cast<float>(i) / 4096.0f, 1.0f / 2.2f);
  }
  float operator()(float x) const { return v[static_cast<size_t>(std::clamp(x, 0.0f, 1.0f) * 4096.0f)]; }
};

/// Approximately Gaussian read noise from one hash per pixel and channel: the sum of its
/// four bytes (Irwin-Hall), scaled to unit variance.
float pixel_noise(int u, int v, int channel, uint32_t seed) {
  const uint32_t h = hash_lattice(u * 3 + channel, v, seed);
  const float s = static_cast<float>((h & 0xFF) + ((h >> 8) & 0xFF) + ((h >> 16) & 0xFF) + (h >> 24));
  return (s - 510.0f) * (1.0f / 147.2f);  // mean 4 * 127.5, sd sqrt(4 * (256^2 - 1) / 12)
}

}  // namespace

ViewImages render_view(const Scene& scene, const std::vector<Primitive>& dynamic, const CameraModel& cam,
                       const Eigen::Isometry3d& map_T_optical, const SensorModel& sensor,
                       const RenderSettings& settings) {
  ViewImages out;
  out.rgb.create(cam.height, cam.width, CV_8UC3);
  out.depth.create(cam.height, cam.width, CV_32F);
  out.label.create(cam.height, cam.width, CV_8U);
  const std::vector<Culled> objects = cull(scene, dynamic, cam, map_T_optical, 250.0);
  constexpr int kBand = 8;
  const int bands = (cam.height + kBand - 1) / kBand;
  std::vector<std::vector<Culled>> per_band(bands);
  for (const Culled& c : objects)
    for (int b = c.v0 / kBand; b <= c.v1 / kBand; ++b) per_band[b].push_back(c);
  static const GammaTable gamma;
  const Eigen::Matrix3d R = map_T_optical.linear();
  const Vector3d o = map_T_optical.translation();
  const int ss = std::max(1, settings.supersample);
  const double pixel_angle = 1.0 / (std::sqrt(cam.fx * cam.fy) * ss);
  const double rmax2 = cam.cx * cam.cx + cam.cy * cam.cy;
  cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& range) {
    for (int b = range.start; b < range.end; ++b) {
      for (int v = b * kBand; v < std::min(cam.height, (b + 1) * kBand); ++v) {
        auto* rgb = out.rgb.ptr<uint8_t>(v);
        auto* depth = out.depth.ptr<float>(v);
        auto* label = out.label.ptr<uint8_t>(v);
        double t_ground = -1.0, t_sample = -1.0;
        for (int u = 0; u < cam.width; ++u) {
          const Vector3d centre = R * Vector3d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
          Vector3f c(0, 0, 0);
          Hit h;
          if (ss == 1) {
            h = trace(scene, per_band[b], u, o, centre, pixel_angle, settings, true, &t_ground);
            c = h.colour;
          } else {
            h = trace(scene, per_band[b], u, o, centre, pixel_angle, settings, false, &t_ground);
            for (int j = 0; j < ss; ++j)
              for (int i = 0; i < ss; ++i) {
                const double du = (i + 0.5) / ss - 0.5, dv = (j + 0.5) / ss - 0.5;
                const Vector3d d = R * Vector3d((u + du - cam.cx) / cam.fx, (v + dv - cam.cy) / cam.fy, 1.0);
                c += trace(scene, per_band[b], u, o, d, pixel_angle, settings, true, &t_sample).colour;
              }
            c /= static_cast<float>(ss * ss);
          }
          depth[u] = std::isfinite(h.t) ? static_cast<float>(h.t) : 0.0f;
          label[u] = h.label;
          const double r2 = ((u - cam.cx) * (u - cam.cx) + (v - cam.cy) * (v - cam.cy)) / rmax2;
          const float g = static_cast<float>(sensor.gain * (1.0 - sensor.vignetting * r2));
          for (int ch = 0; ch < 3; ++ch) {
            const float dn = gamma(c[ch] * g) +
                             static_cast<float>(sensor.noise_sigma) * pixel_noise(u, v, ch, sensor.noise_seed);
            rgb[3 * u + ch] = static_cast<uint8_t>(std::clamp(dn + 0.5f, 0.0f, 255.0f));
          }
        }
      }
    }
  }, bands);
  return out;
}

OrthoImages render_ortho(const Scene& scene, const std::vector<Primitive>& extra, double x0, double y0, int width,
                         int height, double resolution, int supersample) {
  OrthoImages out;
  out.rgb.create(height, width, CV_32FC3);
  out.road.create(height, width, CV_8U);
  out.label.create(height, width, CV_8U);
  // The extra objects are indexed by a scene of their own (no roads needed).
  const Scene extras(RoadNetwork({}), Terrain(), extra, 0);
  const int ss = std::max(1, supersample);
  const double fp = resolution / ss;
  const Vector3d down(0, 0, -1);
  cv::parallel_for_(cv::Range(0, height), [&](const cv::Range& range) {
    std::vector<int> near, near_extra;
    for (int r = range.start; r < range.end; ++r) {
      auto* rgb = out.rgb.ptr<float>(r);
      for (int c = 0; c < width; ++c) {
        Vector3f sum(0, 0, 0);
        uint8_t centre_label = kLabelOther;
        for (int j = 0; j < ss; ++j)
          for (int i = 0; i < ss; ++i) {
            const double x = x0 + (c + (i + 0.5) / ss) * resolution;
            const double y = y0 + (height - r - 1 + (j + 0.5) / ss) * resolution;
            const Vector3d o(x, y, scene.terrain().height(x, y) + 300.0);
            double best = 300.0 + 1e-6;
            const Primitive* obj = nullptr;
            Vector3d n(0, 0, 1);
            scene.statics_near(x, y, 0.0, &near);
            extras.statics_near(x, y, 0.0, &near_extra);
            auto test = [&](const Primitive& p) {
              double t;
              Vector3d nn;
              if (intersect(p, o, down, 1e-3, best, &t, &nn)) {
                best = t;
                obj = &p;
                n = nn;
              }
            };
            for (int k : near) test(scene.statics()[k]);
            for (int k : near_extra) test(extras.statics()[k]);
            Vector3f albedo;
            uint8_t label;
            if (obj) {
              albedo = primitive_albedo(*obj, o + best * down, n, fp);
              label = obj->label;
            } else {
              const Eigen::Vector2d g = scene.terrain().gradient(x, y);
              n = Vector3d(-g.x(), -g.y(), 1.0).normalized();
              const SurfaceSample s = scene.ground(x, y, fp);
              albedo = s.albedo;
              label = s.label;
            }
            sum += shade(albedo, n, scene.sun());
            if (j == ss / 2 && i == ss / 2) centre_label = label;
          }
        sum /= static_cast<float>(ss * ss);
        for (int ch = 0; ch < 3; ++ch) rgb[3 * c + ch] = sum[ch];
        out.label.at<uint8_t>(r, c) = centre_label;
        const double xc = x0 + (c + 0.5) * resolution, yc = y0 + (height - r - 0.5) * resolution;
        out.road.at<uint8_t>(r, c) = scene.roads().on_road(xc, yc) ? 1 : 0;
      }
    }
  });
  return out;
}

}  // namespace satloc::sim
