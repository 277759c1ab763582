#pragma once
/// @file
/// Deterministic, band-limited procedural noise evaluated in world coordinates.
///
/// Every texture of the simulator is a function of the world position and a seed, never
/// of the image: the same ground point has the same albedo in every frame and in the
/// satellite render, which is what makes stereo and frame-to-frame matching meaningful.
/// Each function takes a `footprint` (the size in metres of the area one pixel sees) and
/// removes the detail finer than it, replacing it by its mean. This analytic pre-filter is
/// the anti-aliasing of the renderer: it costs one sample per pixel, where supersampling
/// would cost 4 to 16, and it keeps distant asphalt from shimmering between frames.

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace satloc::sim {

/// 32-bit integer hash of a lattice point and a seed (a murmur3-style finalizer; chosen
/// over std::hash because its output is specified and identical on every platform).
inline uint32_t hash_lattice(int32_t x, int32_t y, uint32_t seed) {
  uint32_t h = seed * 0x9E3779B1u ^ static_cast<uint32_t>(x) * 0x85EBCA77u ^
               static_cast<uint32_t>(y) * 0xC2B2AE3Du;
  h ^= h >> 16;
  h *= 0x7FEB352Du;
  h ^= h >> 15;
  h *= 0x846CA68Bu;
  h ^= h >> 16;
  return h;
}

/// Uniform value in [0, 1) from a lattice hash.
inline float hash_unit(int32_t x, int32_t y, uint32_t seed) {
  return static_cast<float>(hash_lattice(x, y, seed) >> 8) * (1.0f / 16777216.0f);
}

// Divisions are written as products with reciprocals throughout: the texture loops are
// bound by them otherwise (a vector division takes several times a product's time), and
// the compiler folds the reciprocal of a constant (it may not turn x / c into x * (1 / c)
// itself, which differs in the last bit).

namespace noise_detail {
inline float smooth(float t) { return t * t * (3.0f - 2.0f * t); }
inline float lerp(float a, float b, float t) { return a + (b - a) * t; }
/// floor() as an integer, without branches so that loops over points vectorize (equal
/// to std::floor for |g| < 2^31, which world coordinates over texture cells are).
inline int32_t floor_int(double g) {
  const auto i = static_cast<int32_t>(g);
  return i - (g < static_cast<double>(i) ? 1 : 0);
}
}  // namespace noise_detail

/// Smooth value noise in [0, 1] with features of size 1 / `inverse_wavelength` metres.
inline float value_noise_inv(double x, double y, double inverse_wavelength, uint32_t seed) {
  const double gx = x * inverse_wavelength;
  const double gy = y * inverse_wavelength;
  const int32_t ix = noise_detail::floor_int(gx);
  const int32_t iy = noise_detail::floor_int(gy);
  const auto fx = static_cast<double>(ix);
  const auto fy = static_cast<double>(iy);
  const float tx = noise_detail::smooth(static_cast<float>(gx - fx));
  const float ty = noise_detail::smooth(static_cast<float>(gy - fy));
  const float a = hash_unit(ix, iy, seed);
  const float b = hash_unit(ix + 1, iy, seed);
  const float c = hash_unit(ix, iy + 1, seed);
  const float d = hash_unit(ix + 1, iy + 1, seed);
  return noise_detail::lerp(noise_detail::lerp(a, b, tx), noise_detail::lerp(c, d, tx), ty);
}

/// Smooth value noise in [0, 1] with features of size `wavelength` metres.
inline float value_noise(double x, double y, double wavelength, uint32_t seed) {
  return value_noise_inv(x, y, 1.0 / wavelength, seed);
}

/// Weight in [0, 1] of a detail of size `wavelength` seen through a pixel of size
/// `footprint`: 1 when the detail spans two pixels or more, 0 below one pixel.
inline float detail_weight(double wavelength, double footprint) {
  // No branch (loops over points vectorize only without one): a footprint <= 0 divides
  // by zero, which gives the weight 1.
  const double r = wavelength / (footprint > 0.0 ? footprint : 0.0) - 1.0;
  return static_cast<float>(std::min(std::max(r, 0.0), 1.0));
}

/// detail_weight() from the reciprocal of the footprint (infinite for a footprint <= 0).
inline float detail_weight_inv(double wavelength, double inverse_footprint) {
  const double r = wavelength * inverse_footprint - 1.0;
  return static_cast<float>(std::min(std::max(r, 0.0), 1.0));
}

/// 1 / footprint, infinite for a footprint <= 0 (every detail shows).
inline double inverse_footprint(double footprint) {
  return 1.0 / (footprint > 0.0 ? footprint : 0.0);
}

/// Fractal sum of `octaves` value-noise octaves, from `wavelength` down by halves, each
/// faded out by detail_weight(). Zero mean, amplitude about +-0.5.
inline float fbm(double x, double y, double wavelength, int octaves, double footprint, uint32_t seed) {
  // The octaves end at the first one under the footprint (the finer ones are under it
  // too). Written without a break so that loops over points vectorize: an octave under
  // the footprint has weight 0 and adds nothing, and the norm counts the octaves up to
  // the first of them (the weight falls with the octave, so the previous one tells).
  if (octaves <= 0) return 0.0f;
  float sum = 0.0f;
  float amplitude = 0.5f;
  float norm = 0.0f;
  float previous = 1.0f;
  double w = wavelength, inv_w = 1.0 / wavelength;
  const double inv_fp = inverse_footprint(footprint);
#pragma GCC unroll 8
  for (int k = 0; k < octaves; ++k) {
    norm += previous > 0.0f ? amplitude : 0.0f;
    const float weight = detail_weight_inv(w, inv_fp);
    sum += amplitude * weight * (value_noise_inv(x, y, inv_w, seed + 7919u * static_cast<uint32_t>(k)) - 0.5f);
    previous = weight;
    amplitude *= 0.5f;
    w *= 0.5;
    inv_w *= 2.0;
  }
  return sum / norm;
}

/// Sparse round speckles (stones, grit, grass blades) on a grid of `cell` metres: returns
/// the covered fraction in [0, 1] of the pixel and the speckle's own brightness in [0, 1].
/// `density` is the share of cells that hold a speckle.
inline float speckles(double x, double y, double cell, double density, double footprint, uint32_t seed,
                     float* brightness) {
  const double gx = x * (1.0 / cell);
  const double gy = y * (1.0 / cell);
  const int32_t ix = noise_detail::floor_int(gx);
  const int32_t iy = noise_detail::floor_int(gy);
  const uint32_t h = hash_lattice(ix, iy, seed);
  // (small unsigned fields go through int32_t: the same value, and vectorizable)
  const float present = static_cast<float>(static_cast<int32_t>(h & 0xFFFFu)) * (1.0f / 65535.0f);
  *brightness = static_cast<float>(static_cast<int32_t>((h >> 16) & 0xFFu)) * (1.0f / 255.0f);
  // Radius 0.2-0.4 cells, centre jittered by at most 0.1 cell: the speckle never leaves
  // its own cell, so one hash lookup suffices. Within the cell, in float (in cells: the
  // position in the cell is exact to 1e-7 of it).
  const float radius = 0.2f + 0.2f * static_cast<float>(static_cast<int32_t>((h >> 24) & 0xFu)) * (1.0f / 15.0f);
  const float jx = 0.5f + 0.2f * (static_cast<float>(static_cast<int32_t>((h >> 28) & 0x3u)) * (1.0f / 3.0f) - 0.5f);
  const float jy = 0.5f + 0.2f * (static_cast<float>(static_cast<int32_t>((h >> 30) & 0x3u)) * (1.0f / 3.0f) - 0.5f);
  const float mean_cover = static_cast<float>(density * 3.14159) * radius * radius;
  const float dx = static_cast<float>(gx - ix) - jx;
  const float dy = static_cast<float>(gy - iy) - jy;
  const float dist = std::sqrt(dx * dx + dy * dy);
  // The footprint in cells (and its reciprocal, the edge's, at least 1e-4 m).
  const auto t = static_cast<float>(footprint * (1.0 / cell));
  const auto inv_edge = static_cast<float>(cell / std::max(footprint, 1e-4));
  const float cover = std::clamp((radius - dist) * inv_edge + 0.5f, 0.0f, 1.0f);
  // Blend towards the mean as the footprint approaches the cell size; above it only the
  // average survives. (Selects, not early returns, so that loops over points vectorize.)
  const float blended = present > static_cast<float>(density) ? 0.0f : cover * (1.0f - t) + mean_cover * t;
  return footprint >= cell ? mean_cover : blended;
}

/// Fraction of the pixel interval [p - footprint/2, p + footprint/2] covered by the band
/// [a, b]: exact box-filtered coverage, used to draw anti-aliased lines and stripes.
inline float band_coverage(double p, double a, double b, double footprint) {
  if (footprint <= 1e-6) return (p >= a && p < b) ? 1.0f : 0.0f;
  const double lo = std::max(a, p - 0.5 * footprint);
  const double hi = std::min(b, p + 0.5 * footprint);
  return static_cast<float>(std::clamp((hi - lo) / footprint, 0.0, 1.0));
}

/// A pixel footprint (metres) with its reciprocal, for the band_coverage() of many bands
/// at one point (one division instead of one per band).
struct Footprint {
  double size, inverse;
  explicit Footprint(double s) : size(s), inverse(1.0 / s) {}
  /// With the reciprocal `inverse_s` = 1 / s already known (computed in a vector loop).
  Footprint(double s, double inverse_s) : size(s), inverse(inverse_s) {}
};

/// band_coverage() with the footprint's reciprocal.
inline float band_coverage(double p, double a, double b, const Footprint& f) {
  if (f.size <= 1e-6) return (p >= a && p < b) ? 1.0f : 0.0f;
  const double lo = std::max(a, p - 0.5 * f.size);
  const double hi = std::min(b, p + 0.5 * f.size);
  return static_cast<float>(std::clamp((hi - lo) * f.inverse, 0.0, 1.0));
}

/// x modulo m with the sign of x, as std::fmod (within rounding; no call into libm),
/// for |x / m| < 2^63.
inline double wrap(double x, double m) {
  return x - static_cast<double>(static_cast<int64_t>(x * (1.0 / m))) * m;
}

/// wrap(x, m) with the reciprocal `inverse_m` = 1 / m given (the same value, no division).
inline double wrap(double x, double m, double inverse_m) {
  return x - static_cast<double>(static_cast<int64_t>(x * inverse_m)) * m;
}

/// Thin dark crack lines where ridged noise crosses zero; returns the darkening in [0, 1].
inline float cracks(double x, double y, double wavelength, double width, double footprint, uint32_t seed) {
  // The noise gradient is about 1/wavelength, so |n - 0.5| * wavelength approximates the
  // distance in metres to the zero crossing; thin cracks fade with their pixel coverage.
  const float n = value_noise(x, y, wavelength, seed) - 0.5f;
  const float n2 = value_noise(x + 17.3, y - 5.1, wavelength * 0.37, seed + 1u) - 0.5f;
  const float dist = std::abs(n + 0.35f * n2) * static_cast<float>(wavelength * 1.6);
  const auto inv_w = static_cast<float>(1.0 / std::max(width, footprint));
  const float strength = static_cast<float>(width) * inv_w;
  return strength * std::clamp(1.0f - dist * inv_w, 0.0f, 1.0f);
}

}  // namespace satloc::sim
