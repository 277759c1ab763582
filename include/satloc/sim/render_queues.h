#pragma once
/// @file
/// Internal to the renderer (renderer.cpp): the samples of an image row queued by the
/// traces, and the loops over them that shade them in batches (they vectorize, and give
/// the values that shading each sample on its own gave).

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "satloc/sim/renderer.h"

namespace satloc::sim::render_detail {

using Eigen::Vector3d;
using Eigen::Vector3f;

/// Object samples of an image row waiting for their albedo (primitive_albedo_batch() of
/// the row at once), then shaded.
///
/// The queues' arrays keep the row's sample count and are written by index (no push_back
/// per array and sample in trace()).
struct ObjectQueue {
  std::vector<const Primitive*> prim;
  std::vector<Vector3d> x, normal;
  std::vector<double> footprint;
  std::vector<float> haze;
  std::vector<int> slot;
  std::vector<Vector3f> albedo;
  int n = 0;  ///< queued samples
  /// Empties the queue, with room for `samples`.
  void reset(size_t samples) {
    n = 0;
    if (slot.size() >= samples) return;
    prim.resize(samples), x.resize(samples), normal.resize(samples), footprint.resize(samples);
    haze.resize(samples), slot.resize(samples);
  }
  void add(const Primitive* p, const Vector3d& px, const Vector3d& pn, double fp, float h, int s) {
    prim[n] = p, x[n] = px, normal[n] = pn, footprint[n] = fp, haze[n] = h, slot[n] = s;
    ++n;
  }
};

/// Sky samples of an image row waiting for their colour (sky_colours() of the row at once).
struct SkyQueue {
  std::vector<double> dx, dy, dz;
  std::vector<int> slot;
  std::vector<float> rgb;
  int n = 0;  ///< queued samples
  /// Empties the queue, with room for `samples`.
  void reset(size_t samples) {
    n = 0;
    if (slot.size() < samples) dx.resize(samples), dy.resize(samples), dz.resize(samples), slot.resize(samples);
  }
  void add(const Vector3d& d, int s) {
    dx[n] = d.x(), dy[n] = d.y(), dz[n] = d.z(), slot[n] = s;
    ++n;
  }
};

/// The ground samples of an image row waiting for their colour: their footprint, normal
/// and haze are computed in one loop over them (which vectorizes), their albedo in one
/// batch (Scene::ground_batch), then they are shaded (shade_ground()).
struct GroundQueue {
  // Queued by trace(): the hit point, the ray's distance and direction, the terrain gradient.
  std::vector<double> x, y, z, t, dx, dy, dz, gx, gy;
  std::vector<int> slot;  ///< where the colour goes in the row's sample buffer
  // Computed by shade_ground().
  std::vector<double> footprint, nx, ny, nz, haze_arg;
  std::vector<float> lit;  ///< 1 in the sun, 0 in shadow
  std::vector<SurfaceSample> albedo;
  int n = 0;  ///< queued samples
  /// Empties the queue, with room for `samples`.
  void reset(size_t samples) {
    n = 0;
    if (slot.size() >= samples) return;
    for (auto* v : {&x, &y, &z, &t, &dx, &dy, &dz, &gx, &gy}) v->resize(samples);
    slot.resize(samples);
  }
  void add(const Vector3d& p, double pt, const Vector3d& d, const Eigen::Vector2d& g, int s) {
    x[n] = p.x(), y[n] = p.y(), z[n] = p.z(), t[n] = pt, dx[n] = d.x(), dy[n] = d.y(), dz[n] = d.z();
    gx[n] = g.x(), gy[n] = g.y(), slot[n] = s;
    ++n;
  }
};

/// Shades the queued object samples into `colours` (indexed by slot), in the shadows of
/// `shadows`' solids.
void shade_objects(const Scene& scene, const Shadows& shadows, ObjectQueue* q, Vector3f* colours);

/// Shades the queued ground samples into `colours`; returns their labels in q->albedo.
void shade_ground(const Scene& scene, const Shadows& shadows, const RenderSettings& settings, double pixel_angle,
                  GroundQueue* q, Vector3f* colours);

/// The sky colours of the queued sky samples, into `colours` and the row's sky cache
/// (`sky`, `sky_known`).
void shade_sky(const Scene& scene, SkyQueue* q, Vector3f* colours, Vector3f* sky, uint8_t* sky_known);

/// 8-bit values of `n` linear sample values of image row v (pixel u, channel ch at
/// 3 u + ch): the gamma table plus read noise, approximately Gaussian from one hash per
/// pixel and channel (the sum of its four bytes, Irwin-Hall, scaled to unit variance). A loop that vectorizes (SSE2, and AVX2
/// where the CPU has it: the same values).
void expose_row(int n, const float* linear, const float* gamma, float sigma, int v, uint32_t seed, float* noise,
                int32_t* index, uint8_t* out);

}  // namespace satloc::sim::render_detail
