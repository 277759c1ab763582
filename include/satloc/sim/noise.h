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

/// Smooth value noise in [0, 1] with features of size `wavelength` metres.
float value_noise(double x, double y, double wavelength, uint32_t seed);

/// Weight in [0, 1] of a detail of size `wavelength` seen through a pixel of size
/// `footprint`: 1 when the detail spans two pixels or more, 0 below one pixel.
float detail_weight(double wavelength, double footprint);

/// Fractal sum of `octaves` value-noise octaves, from `wavelength` down by halves, each
/// faded out by detail_weight(). Zero mean, amplitude about +-0.5.
float fbm(double x, double y, double wavelength, int octaves, double footprint, uint32_t seed);

/// Sparse round speckles (stones, grit, grass blades) on a grid of `cell` metres: returns
/// the covered fraction in [0, 1] of the pixel and the speckle's own brightness in [0, 1].
/// `density` is the share of cells that hold a speckle.
float speckles(double x, double y, double cell, double density, double footprint, uint32_t seed,
               float* brightness);

/// Fraction of the pixel interval [p - footprint/2, p + footprint/2] covered by the band
/// [a, b]: exact box-filtered coverage, used to draw anti-aliased lines and stripes.
float band_coverage(double p, double a, double b, double footprint);

/// Thin dark crack lines where ridged noise crosses zero; returns the darkening in [0, 1].
float cracks(double x, double y, double wavelength, double width, double footprint, uint32_t seed);

}  // namespace satloc::sim
