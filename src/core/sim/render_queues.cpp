#include "satloc/sim/render_queues.h"

#include <algorithm>
#include <cmath>

#include "satloc/sim/noise.h"
#include "satloc/sim/primitives.h"

namespace satloc::sim::render_detail {

namespace {

/// The sky colours (RGB at rgb[3 i]) of `n` rays (not unit): a gradient from the horizon
/// to the zenith, and clouds on a virtual plane (texture without parallax: they are at
/// infinity anyway). A loop over the rays that vectorizes (SSE2, and AVX2 where the CPU
/// has it: the same values); the direction is normalized as Eigen's normalized() does.
__attribute__((target_clones("avx2", "default"))) void sky_colours(int n, const double* dx, const double* dy,
                                                                   const double* dz, uint32_t seed, float* rgb) {
  const float horizon[3] = {0.78f, 0.82f, 0.88f}, zenith[3] = {0.22f, 0.36f, 0.68f};
  for (int i = 0; i < n; ++i) {
    const double len = std::sqrt(dx[i] * dx[i] + dy[i] * dy[i] + dz[i] * dz[i]);
    const double ux = dx[i] / len, uy = dy[i] / len, uz = dz[i] / len;
    const float up = std::sqrt(static_cast<float>(std::clamp(uz, 0.0, 1.0)));
    // Clouds above 0.01 (a select, not a branch, so that the loop vectorizes).
    const bool clouds = uz > 0.01;
    const double k = 1.0 / (clouds ? uz : 1.0);
    const float cloud = std::clamp(2.0f * (value_noise(ux * k, uy * k, 1.2, seed + 91u) +
                                           0.5f * value_noise(ux * k, uy * k, 0.4, seed + 92u)) -
                                       1.6f,
                                   0.0f, 1.0f);
    for (int ch = 0; ch < 3; ++ch) {
      const float c = horizon[ch] + (zenith[ch] - horizon[ch]) * up;
      rgb[3 * i + ch] = clouds ? c + (0.95f - c) * cloud : c;
    }
  }
}

/// The footprint, unit normal and haze exponent of `n` queued ground samples: a loop
/// that vectorizes (SSE2, and AVX2 where the CPU has it: the same values). The arrays do
/// not overlap (__restrict: without it, the overlap tests of its 12 arrays were more than
/// the compiler makes, and the loop stayed scalar).
__attribute__((target_clones("avx2", "default"))) void ground_geometry(
    int n, const double* __restrict t, const double* __restrict dx, const double* __restrict dy,
    const double* __restrict dz, const double* __restrict gx, const double* __restrict gy, double pixel_angle,
    double haze_m, double* __restrict footprint, double* __restrict nx, double* __restrict ny,
    double* __restrict nz, double* __restrict haze_arg) {
  const double inv_haze = -1.0 / haze_m;
  for (int i = 0; i < n; ++i) {
    const double dnorm = std::sqrt(dx[i] * dx[i] + dy[i] * dy[i] + dz[i] * dz[i]);
    const double dist = t[i] * dnorm;
    const double ax = -gx[i], ay = -gy[i];
    const double uz = 1.0 / std::sqrt(ax * ax + ay * ay + 1.0);
    const double ux = ax * uz, uy = ay * uz;
    // The footprint's cosine and root in float (a footprint to 1e-7 of itself is plenty).
    const float cosine =
        std::max(0.02f, static_cast<float>(std::abs(ux * dx[i] + uy * dy[i] + uz * dz[i])) / static_cast<float>(dnorm));
    // Geometric mean of the across and along (foreshortened) footprints.
    footprint[i] = static_cast<float>(dist * pixel_angle) / std::sqrt(cosine);
    nx[i] = ux, ny[i] = uy, nz[i] = uz;
    haze_arg[i] = dist * inv_haze;
  }
}

}  // namespace

/// Shades the queued object samples into `colours`.
void shade_objects(const Scene& scene, const Shadows& shadows, ObjectQueue* q, Vector3f* colours) {
  const int n = q->n;
  q->albedo.resize(static_cast<size_t>(n));
  primitive_albedo_batch(n, q->prim.data(), q->x.data(), q->normal.data(), q->footprint.data(), q->albedo.data());
  const Vector3d& sun = scene.sun();
  for (int i = 0; i < n; ++i) {
    // Faces turned from the sun get no direct light: no shadow test needed.
    const float lit = q->normal[i].dot(sun) > 0.0 ? shadows.lit(q->x[i], q->prim[i]) : 1.0f;
    const Vector3f c = scene.shade(q->albedo[i], q->normal[i], lit);
    colours[q->slot[i]] = c + (Vector3f(0.70f, 0.74f, 0.80f) - c) * q->haze[i];
  }
}

/// Shades the queued ground samples into `colours`; returns their labels in queue->albedo.
void shade_ground(const Scene& scene, const Shadows& shadows, const RenderSettings& settings, double pixel_angle,
                  GroundQueue* q, Vector3f* colours) {
  const int n = q->n;
  for (auto* v : {&q->footprint, &q->nx, &q->ny, &q->nz, &q->haze_arg}) v->resize(static_cast<size_t>(n));
  ground_geometry(n, q->t.data(), q->dx.data(), q->dy.data(), q->dz.data(), q->gx.data(), q->gy.data(), pixel_angle,
                  settings.haze_m, q->footprint.data(), q->nx.data(), q->ny.data(), q->nz.data(), q->haze_arg.data());
  q->albedo.resize(static_cast<size_t>(n));
  scene.ground_batch(n, q->x.data(), q->y.data(), q->footprint.data(), q->albedo.data());
  q->lit.resize(static_cast<size_t>(n));
  const Vector3d& sun = scene.sun();
  for (int i = 0; i < n; ++i) {
    const Vector3d normal(q->nx[i], q->ny[i], q->nz[i]);
    q->lit[i] = normal.dot(sun) > 0.0 ? shadows.lit(Vector3d(q->x[i], q->y[i], q->z[i]), nullptr) : 1.0f;
  }
  for (int i = 0; i < n; ++i) {
    const float haze = 1.0f - std::exp(static_cast<float>(q->haze_arg[i]));
    const Vector3f c = scene.shade(q->albedo[i].albedo, Vector3d(q->nx[i], q->ny[i], q->nz[i]), q->lit[i]);
    colours[q->slot[i]] = c + (Vector3f(0.70f, 0.74f, 0.80f) - c) * haze;
  }
}

void shade_sky(const Scene& scene, SkyQueue* q, Vector3f* colours, Vector3f* sky, uint8_t* sky_known) {
  const int n = q->n;
  q->rgb.resize(3 * static_cast<size_t>(n));
  sky_colours(n, q->dx.data(), q->dy.data(), q->dz.data(), scene.seed(), q->rgb.data());
  for (int i = 0; i < n; ++i) {
    const int k = q->slot[i];
    sky[k] = colours[k] = Vector3f(q->rgb[3 * i], q->rgb[3 * i + 1], q->rgb[3 * i + 2]);
    sky_known[k] = 1;
  }
}

__attribute__((target_clones("avx2", "default"))) void expose_row(int n, const float* linear, const float* gamma,
                                                                  float sigma, int v, uint32_t seed, float* noise,
                                                                  int32_t* index, uint8_t* out) {
  for (int i = 0; i < n; ++i) {
    index[i] = static_cast<int32_t>(std::min(std::max(linear[i], 0.0f), 1.0f) * 4096.0f);
    const uint32_t h = hash_lattice(i, v, seed);  // pixel_noise(u, v, ch) with i = 3 u + ch
    const auto s = static_cast<float>(static_cast<int32_t>((h & 0xFF) + ((h >> 8) & 0xFF) + ((h >> 16) & 0xFF) +
                                                           (h >> 24)));
    noise[i] = sigma * ((s - 510.0f) * (1.0f / 147.2f));  // sd sqrt(4 (256^2 - 1) / 12)
  }
  // The table lookup on its own, then the rest in loops that vectorize: as one loop it
  // stayed scalar, with two branches per value (three quarters of this function's time).
  for (int i = 0; i < n; ++i) noise[i] += gamma[index[i]];
  for (int i = 0; i < n; ++i) index[i] = static_cast<int32_t>(std::min(std::max(noise[i] + 0.5f, 0.0f), 255.0f));
  for (int i = 0; i < n; ++i) out[i] = static_cast<uint8_t>(index[i]);
}

}  // namespace satloc::sim::render_detail
