#include "satloc/sim/renderer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <opencv2/core/utility.hpp>

#include "satloc/sim/noise.h"
#include "satloc/sim/render_queues.h"
#include "satloc/sim/terrain_rays.h"

namespace satloc::sim {

using Eigen::Vector3d;
using Eigen::Vector3f;
using namespace render_detail;

namespace {

struct Culled {
  const Primitive* p;
  int u0, u1, v0, v1;
  /// The centre minus the camera's origin, and |that|^2 - R^2 for a radius R a little
  /// above bounding_radius(): where it is positive (the camera outside the sphere), a
  /// ray from the origin misses the sphere when misses_sphere() says so.
  Vector3d oc;
  double outside;
  Vector3d local_origin;  ///< local_point() of the camera's origin

  /// True when the ray along `d` (squared length `dd`) surely misses the solid. Exact:
  /// the margin in R (1e-4 m) is far above the rounding of the test at 250 m.
  bool misses_sphere(const Vector3d& d, double dd) const {
    if (!(outside > 0.0)) return false;
    const double along = oc.dot(d);
    return along <= 0.0 || outside * dd > along * along;
  }
};

struct Hit {
  double t = std::numeric_limits<double>::infinity();
  uint8_t label = kLabelSky;
  Vector3f colour{0, 0, 0};
  bool ground_pending = false;  ///< a ground sample: its colour comes from the row's batch
  bool sky_pending = false;     ///< a sky sample whose colour comes from the row's sky batch
  bool object_pending = false;  ///< an object sample whose colour comes from the row's object batch
};

/// Culled objects per image band (kBand rows) and per tile of kTile columns, in the
/// order of the culled list (which decides ties).
constexpr int kBand = 8;
constexpr int kTile = 32;

/// One ray through the scene, whose ground hit `ground` is known. `pixel_angle` (radians
/// per pixel) sets the texture filter. With `colour`, a ground hit is queued in `queue`
/// (slot `slot`) instead of shaded; without it, only the depth and the label are found.
/// `sky` caches the sky colour of this sample (the same for both cameras of a stereo pair);
/// when it is not known yet, the sample is queued in `sky_queue`.
inline __attribute__((always_inline)) Hit trace(const Scene& scene, const std::vector<const Culled*>& objects, int u,
                                                const Vector3d& o, const Vector3d& d, const TerrainHit& ground,
                                                double pixel_angle, const RenderSettings& settings, bool colour,
                                                GroundQueue* queue, SkyQueue* sky_queue, ObjectQueue* object_queue,
                                                int slot, const Vector3f* sky, const uint8_t* sky_known) {
  Hit hit;
  const double tg = ground.t;
  const Eigen::Vector2d& g = ground.g;
  const bool on_ground = ground.hit;
  double best = on_ground ? tg : settings.max_range;
  const Primitive* obj = nullptr;
  Vector3d obj_n;
  const double dd = objects.empty() ? 0.0 : d.squaredNorm();
  for (const Culled* c : objects) {
    if (u < c->u0 || u > c->u1 || c->misses_sphere(d, dd)) continue;
    double t;
    Vector3d n;
    if (intersect_from(*c->p, c->local_origin, d, 1e-3, best, &t, &n)) {
      best = t;
      obj = c->p;
      obj_n = n;
    }
  }
  if (!obj && !on_ground) {
    if (colour) {
      if (*sky_known) {
        hit.colour = *sky;
      } else {
        sky_queue->add(d, slot);
        hit.sky_pending = true;
      }
    }
    return hit;
  }
  hit.t = best;
  const Vector3d x = o + best * d;
  if (obj) {
    hit.label = obj->label;
    if (!colour) return hit;
    const double dist = best * d.norm();
    const float haze = static_cast<float>(1.0 - std::exp(-dist / settings.haze_m));
    const double cosine = std::max(0.05, std::abs(obj_n.dot(d)) / d.norm());
    object_queue->add(obj, x, obj_n, dist * pixel_angle / std::sqrt(cosine), haze, slot);
    hit.object_pending = true;
    return hit;
  }
  if (!colour) {
    hit.label = scene.roads().on_road(x.x(), x.y()) ? kLabelRoad : kLabelOther;
    return hit;
  }
  queue->add(x, best, d, g, slot);
  hit.ground_pending = true;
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
    const double radius = bounding_radius(*p) * (1.0 + 1e-6) + 1e-4;
    Culled c{p, 0, 0, 0, 0, p->centre - o, 0.0, local_point(*p, o)};
    c.outside = c.oc.squaredNorm() - radius * radius;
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
};

/// The part of a view that does not change from row to row.
struct ViewSetup {
  const CameraModel* cam;
  Eigen::Matrix3d R;
  Vector3d o;
  const SensorModel* sensor;
  ViewImages* out;
  std::vector<std::vector<const Culled*>> tiles;  ///< per band and column tile
  std::vector<Culled> objects;
  int tiles_per_row = 1;

  ViewSetup(const Scene& scene, const std::vector<Primitive>& dynamic, const CameraModel& c,
            const Eigen::Isometry3d& map_T_optical, const SensorModel& s, ViewImages* images)
      : cam(&c), R(map_T_optical.linear()), o(map_T_optical.translation()), sensor(&s), out(images) {
    out->rgb.create(c.height, c.width, CV_8UC3);
    out->depth.create(c.height, c.width, CV_32F);
    out->label.create(c.height, c.width, CV_8U);
    objects = cull(scene, dynamic, c, map_T_optical, 250.0);
    const int bands = (c.height + kBand - 1) / kBand;
    tiles_per_row = (c.width + kTile - 1) / kTile;
    tiles.assign(static_cast<size_t>(bands) * tiles_per_row, {});
    for (const Culled& o : objects)
      for (int b = o.v0 / kBand; b <= o.v1 / kBand; ++b)
        for (int t = o.u0 / kTile; t <= o.u1 / kTile; ++t) tiles[static_cast<size_t>(b) * tiles_per_row + t].push_back(&o);
  }
};

/// The rays of one image row of a view and their ground hits: per pixel the centre ray,
/// with supersampling also the samples (pixel u, sub-row j, column i at u spp + j ss + i).
struct RowRays {
  std::vector<Vector3d> centre_dir, sample_dir;
  std::vector<TerrainHit> centre, sample;
};

/// Per-thread buffers of one image row.
struct RowBuffers {
  std::vector<RowRays> rays;  ///< per view
  std::vector<Vector3d> chain_dir;  ///< the rays of one sub-row's chain (supersampling)
  std::vector<TerrainHit> chain;
  std::vector<Vector3f> colours, sky;
  std::vector<float> linear, noise, gain;
  std::vector<int32_t> index;
  std::vector<uint8_t> sky_known;
  std::vector<int> pending_label;  ///< pixels whose label is that of their queued ground sample (ss == 1)
  GroundQueue queue;
  SkyQueue sky_queue;
  ObjectQueue object_queue;
  /// Per image column u of the camera `columns_of`: (u - cx) / fx, the x of the pixel
  /// ray, and (u - cx)^2, for the vignetting (the same for every row: no division per pixel).
  std::vector<double> column_x, column_r2;
  CameraModel columns_of{0, 0, 0, 0, 0, 0};

  void set_columns(const CameraModel& cam) {
    if (cam.width == columns_of.width && cam.cx == columns_of.cx && cam.fx == columns_of.fx) return;
    columns_of = cam;
    column_x.resize(static_cast<size_t>(cam.width));
    column_r2.resize(static_cast<size_t>(cam.width));
    for (int u = 0; u < cam.width; ++u) {
      column_x[u] = (u - cam.cx) / cam.fx;
      column_r2[u] = (u - cam.cx) * (u - cam.cx);
    }
  }
};

/// Renders row v of a view. `share_sky`: the sky colours in `buf` are those of this
/// row's samples in another view with the same orientation (stereo pair).
void render_row(const Scene& scene, const Shadows& shadows, const ViewSetup& view, const RenderSettings& settings,
                int v, bool share_sky, const RowRays& rays, RowBuffers* buf) {
  static const GammaTable gamma;
  const CameraModel& cam = *view.cam;
  const int ss = std::max(1, settings.supersample);
  const int spp = ss * ss;
  const double pixel_angle = 1.0 / (std::sqrt(cam.fx * cam.fy) * ss);
  const double rmax2 = cam.cx * cam.cx + cam.cy * cam.cy;
  const size_t samples = static_cast<size_t>(cam.width) * spp;
  buf->colours.resize(samples);
  buf->sky.resize(samples);
  if (!share_sky) buf->sky_known.assign(samples, 0);
  buf->queue.reset(samples);
  buf->sky_queue.reset(samples);
  buf->object_queue.reset(samples);
  auto* rgb = view.out->rgb.ptr<uint8_t>(v);
  auto* depth = view.out->depth.ptr<float>(v);
  auto* label = view.out->label.ptr<uint8_t>(v);
  const std::vector<const Culled*>* band_tiles = &view.tiles[static_cast<size_t>(v / kBand) * view.tiles_per_row];
  std::vector<int>& pending_label = buf->pending_label;
  pending_label.clear();
  for (int u = 0; u < cam.width; ++u) {
    const std::vector<const Culled*>& objects = band_tiles[u / kTile];
    const int s0 = u * spp;
    Hit h;
    if (ss == 1) {
      h = trace(scene, objects, u, view.o, rays.centre_dir[u], rays.centre[u], pixel_angle, settings, true,
                &buf->queue, &buf->sky_queue, &buf->object_queue, s0, &buf->sky[s0], &buf->sky_known[s0]);
      if (!h.ground_pending && !h.sky_pending && !h.object_pending) buf->colours[s0] = h.colour;
    } else {
      h = trace(scene, objects, u, view.o, rays.centre_dir[u], rays.centre[u], pixel_angle, settings, false,
                nullptr, nullptr, nullptr, 0, nullptr, nullptr);
      for (int k = s0; k < s0 + spp; ++k) {
        const Hit hs = trace(scene, objects, u, view.o, rays.sample_dir[k], rays.sample[k], pixel_angle, settings,
                             true, &buf->queue, &buf->sky_queue, &buf->object_queue, k, &buf->sky[k],
                             &buf->sky_known[k]);
        if (!hs.ground_pending && !hs.sky_pending && !hs.object_pending) buf->colours[k] = hs.colour;
      }
    }
    depth[u] = std::isfinite(h.t) ? static_cast<float>(h.t) : 0.0f;
    label[u] = h.label;
    if (h.ground_pending) pending_label.push_back(u);
  }
  shade_ground(scene, shadows, settings, pixel_angle, &buf->queue, buf->colours.data());
  shade_objects(scene, shadows, &buf->object_queue, buf->colours.data());
  shade_sky(scene, &buf->sky_queue, buf->colours.data(), buf->sky.data(), buf->sky_known.data());
  for (size_t i = 0; i < pending_label.size(); ++i) label[pending_label[i]] = buf->queue.albedo[i].label;
  const SensorModel& sensor = *view.sensor;
  buf->linear.resize(3 * static_cast<size_t>(cam.width));
  buf->set_columns(cam);
  const double row_r2 = (v - cam.cy) * (v - cam.cy);
  // The vignetting gains first, in a loop that vectorizes (a division per pixel).
  buf->gain.resize(static_cast<size_t>(cam.width));
  float* gain = buf->gain.data();
  const double* column_r2 = buf->column_r2.data();
  const double exposure = sensor.gain, vignetting = sensor.vignetting;
  for (int u = 0; u < cam.width; ++u)
    gain[u] = static_cast<float>(exposure * (1.0 - vignetting * ((column_r2[u] + row_r2) / rmax2)));
  for (int u = 0; u < cam.width; ++u) {
    Vector3f c(0, 0, 0);
    if (ss == 1) {
      c = buf->colours[u];
    } else {
      for (int k = 0; k < spp; ++k) c += buf->colours[u * spp + k];
      c /= static_cast<float>(spp);
    }
    for (int ch = 0; ch < 3; ++ch) buf->linear[3 * u + ch] = c[ch] * gain[u];
  }
  buf->noise.resize(buf->linear.size());
  buf->index.resize(buf->linear.size());
  expose_row(3 * cam.width, buf->linear.data(), gamma.v.data(), static_cast<float>(sensor.noise_sigma), v,
             sensor.noise_seed, buf->noise.data(), buf->index.data(), rgb);
}

/// The rays of row v of each view and their ground hits (terrain_hits_along() of each
/// chain: the pixels' centre rays along the row, and with supersampling one chain per
/// sub-row).
void ground_rows(const Scene& scene, const std::vector<const ViewSetup*>& views, const RenderSettings& settings,
                 int v, RowBuffers* buf) {
  const CameraModel& cam = *views[0]->cam;
  const int ss = std::max(1, settings.supersample);
  const int spp = ss * ss;
  const size_t n = views.size();
  const Terrain& terrain = scene.terrain();
  buf->rays.resize(n);
  buf->set_columns(cam);
  const double row_y = (v - cam.cy) / cam.fy;
  for (size_t i = 0; i < n; ++i) {
    RowRays& r = buf->rays[i];
    const Eigen::Matrix3d& R = views[i]->R;
    r.centre_dir.resize(static_cast<size_t>(cam.width));
    r.centre.resize(static_cast<size_t>(cam.width));
    for (int u = 0; u < cam.width; ++u) r.centre_dir[u] = R * Vector3d(buf->column_x[u], row_y, 1.0);
    terrain_hits_along(terrain, views[i]->o, cam.width, r.centre_dir.data(), settings.max_range, r.centre.data());
    if (ss == 1) continue;
    r.sample_dir.resize(static_cast<size_t>(cam.width) * spp);
    r.sample.resize(static_cast<size_t>(cam.width) * spp);
    std::vector<Vector3d>& chain_dir = buf->chain_dir;
    std::vector<TerrainHit>& chain = buf->chain;
    chain_dir.resize(static_cast<size_t>(cam.width) * ss);
    chain.resize(chain_dir.size());
    for (int j = 0; j < ss; ++j) {
      const double dv = (j + 0.5) / ss - 0.5;
      for (int u = 0; u < cam.width; ++u)
        for (int k = 0; k < ss; ++k) {
          const double du = (k + 0.5) / ss - 0.5;
          chain_dir[static_cast<size_t>(u) * ss + k] = R * Vector3d((u + du - cam.cx) / cam.fx, (v + dv - cam.cy) / cam.fy, 1.0);
        }
      terrain_hits_along(terrain, views[i]->o, static_cast<int>(chain_dir.size()), chain_dir.data(), settings.max_range,
                         chain.data());
      for (int u = 0; u < cam.width; ++u)
        for (int k = 0; k < ss; ++k) {
          const size_t q = static_cast<size_t>(u) * spp + j * ss + k, c = static_cast<size_t>(u) * ss + k;
          r.sample_dir[q] = chain_dir[c];
          r.sample[q] = chain[c];
        }
    }
  }
}

/// Renders several views of one instant in one parallel loop over their bands; views
/// with the same orientation and camera share their sky colours row by row. The
/// objects of the instant (`dynamic`) cast shadows as the scene's solids do.
void render_views(const Scene& scene, const std::vector<Primitive>& dynamic,
                  const std::vector<const ViewSetup*>& views, const RenderSettings& settings) {
  // The moving objects' casters, for this instant's sun rays (a few dozen solids: far
  // below a millisecond).
  const ShadowCasters* statics = scene.shadow_casters();
  const ShadowCasters moving = statics ? ShadowCasters(dynamic, scene.terrain(), scene.sun()) : ShadowCasters();
  const Shadows shadows{statics, statics ? &moving : nullptr};
  const CameraModel& cam = *views[0]->cam;
  const int bands = (cam.height + kBand - 1) / kBand;
  std::vector<bool> shares(views.size(), false);
  for (size_t i = 1; i < views.size(); ++i)
    shares[i] = views[i]->R == views[i - 1]->R && views[i]->cam == views[i - 1]->cam;
  cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& range) {
    // Kept by each thread across bands and frames (no reallocation). On the heap: the
    // address of a thread_local itself, propagated into render_row as a constant, made
    // every use of the buffers there a call to __tls_get_addr.
    thread_local std::unique_ptr<RowBuffers> buffers;
    if (!buffers) buffers = std::make_unique<RowBuffers>();
    RowBuffers* buf = buffers.get();
    for (int b = range.start; b < range.end; ++b)
      for (int v = b * kBand; v < std::min(cam.height, (b + 1) * kBand); ++v) {
        ground_rows(scene, views, settings, v, buf);
        for (size_t i = 0; i < views.size(); ++i)
          render_row(scene, shadows, *views[i], settings, v, shares[i], buf->rays[i], buf);
      }
  }, bands);
}

}  // namespace

ViewImages render_view(const Scene& scene, const std::vector<Primitive>& dynamic, const CameraModel& cam,
                       const Eigen::Isometry3d& map_T_optical, const SensorModel& sensor,
                       const RenderSettings& settings) {
  ViewImages out;
  const ViewSetup view(scene, dynamic, cam, map_T_optical, sensor, &out);
  render_views(scene, dynamic, {&view}, settings);
  return out;
}

std::array<ViewImages, 2> render_stereo(const Scene& scene, const std::vector<Primitive>& dynamic,
                                        const CameraModel& cam, const Eigen::Isometry3d& map_T_left,
                                        const Eigen::Isometry3d& map_T_right, const SensorModel& left_sensor,
                                        const SensorModel& right_sensor, const RenderSettings& settings) {
  std::array<ViewImages, 2> out;
  render_stereo(scene, dynamic, cam, map_T_left, map_T_right, left_sensor, right_sensor, settings, &out);
  return out;
}

void render_stereo(const Scene& scene, const std::vector<Primitive>& dynamic, const CameraModel& cam,
                   const Eigen::Isometry3d& map_T_left, const Eigen::Isometry3d& map_T_right,
                   const SensorModel& left_sensor, const SensorModel& right_sensor, const RenderSettings& settings,
                   std::array<ViewImages, 2>* out) {
  const ViewSetup left(scene, dynamic, cam, map_T_left, left_sensor, &(*out)[0]);
  const ViewSetup right(scene, dynamic, cam, map_T_right, right_sensor, &(*out)[1]);
  render_views(scene, dynamic, {&left, &right}, settings);
}

}  // namespace satloc::sim
