#include "satloc/sim/ground.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "satloc/sim/noise.h"

namespace satloc::sim {

Terrain::Terrain(double amplitude_m, double wavelength_m, uint32_t seed) : amplitude_(amplitude_m) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> angle(0.0, 2.0 * M_PI);
  std::uniform_real_distribution<double> scale(0.7, 1.4);
  double total = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double a = angle(rng);
    const double k = 2.0 * M_PI / (wavelength_m * scale(rng));
    k_[i] = Eigen::Vector2d(std::cos(a), std::sin(a)) * k;
    phase_[i] = angle(rng);
    weight_[i] = 1.0 / (1.0 + i);
    total += weight_[i];
  }
  for (double& w : weight_) w /= total;
}

double Terrain::height(double x, double y) const {
  Eigen::Vector2d g;
  return height_gradient(x, y, &g);
}

Eigen::Vector2d Terrain::gradient(double x, double y) const {
  Eigen::Vector2d g;
  height_gradient(x, y, &g);
  return g;
}

namespace {

// sin and cos of four arguments at once by quadrant reduction and Taylor polynomials on
// [-pi/4, pi/4] (error below 1e-9): the terrain is evaluated at every ground pixel, and
// libm's sincos was a quarter of the render time on hilly worlds. In GCC vector types
// (two SSE2 operations or one AVX operation each), lane by lane the IEEE operations of
// the scalar version that came before (the same bits: see test_sim.cpp), with the
// quadrant's switch as selects.
using V4d = double __attribute__((vector_size(32)));
using V4l = int64_t __attribute__((vector_size(32)));

inline void fast_sincos4(V4d x, V4d* s, V4d* c) {
  // nearbyint() by the 1.5 * 2^52 shift (exact below 2^51, in the default rounding mode);
  // the shifted value's low mantissa bits are the quadrant k mod 4, also for k < 0.
  constexpr double kShift = 6755399441055744.0;
  const V4d y = x * (2.0 / M_PI);
  V4d shifted = y + kShift;
  V4l bits;
  __builtin_memcpy(&bits, &shifted, sizeof bits);
  const V4d k = shifted - kShift;
  const V4d r = (x - k * 1.57079632673412561417) - k * 6.07710050650619224932e-11;
  const V4d r2 = r * r;
  const V4d sr = r * (1.0 + r2 * (-1.0 / 6 + r2 * (1.0 / 120 + r2 * (-1.0 / 5040 + r2 * (1.0 / 362880 -
                                                                                         r2 / 39916800.0)))));
  const V4d cr = 1.0 + r2 * (-0.5 + r2 * (1.0 / 24 + r2 * (-1.0 / 720 + r2 * (1.0 / 40320 - r2 / 3628800.0))));
  // Quadrant q: sin = (q odd ? cr : sr), negated for q = 2, 3; cos = (q odd ? sr : cr),
  // negated for q = 1, 2. Negation flips the sign bit, as unary minus does.
  const V4l q = bits & 3;
  const V4l odd = (q & 1) != 0;
  constexpr int64_t kSign = INT64_MIN;  // the sign bit
  const V4l sign = {kSign, kSign, kSign, kSign};
  V4l sr_bits, cr_bits;
  __builtin_memcpy(&sr_bits, &sr, sizeof sr_bits);
  __builtin_memcpy(&cr_bits, &cr, sizeof cr_bits);
  const V4l s_bits = ((odd & cr_bits) | (~odd & sr_bits)) ^ (((q & 2) != 0) & sign);
  const V4l c_bits = ((odd & sr_bits) | (~odd & cr_bits)) ^ ((((q + 1) & 2) != 0) & sign);
  __builtin_memcpy(s, &s_bits, sizeof *s);
  __builtin_memcpy(c, &c_bits, sizeof *c);
}

}  // namespace

double Terrain::height_gradient(double x, double y, Eigen::Vector2d* g) const {
  g->setZero();
  if (amplitude_ == 0.0) return 0.0;
  // The three waves' sin and cos in one vector pass (the fourth lane is unused); the sums
  // then run wave by wave.
  const V4d kx = {k_[0].x(), k_[1].x(), k_[2].x(), 0.0};
  const V4d ky = {k_[0].y(), k_[1].y(), k_[2].y(), 0.0};
  const V4d phase = {phase_[0], phase_[1], phase_[2], 0.0};
  V4d s, c;
  fast_sincos4(kx * x + ky * y + phase, &s, &c);
  double z = 0.0;
  for (int i = 0; i < 3; ++i) {
    z += weight_[i] * s[i];
    *g += amplitude_ * weight_[i] * c[i] * k_[i];
  }
  return amplitude_ * z;
}

namespace {

using Vec3 = Eigen::Vector3f;

// Texture functions are inlined into the vectorized loops of ground_albedo_batch().
#define SATLOC_SIM_INLINE inline __attribute__((always_inline))

Vec3 mix(const Vec3& a, const Vec3& b, float t) { return a + (b - a) * t; }

/// The noise part of the asphalt at one point (the rest depends on the road coordinates).
struct AsphaltNoise {
  float tone = 0.f;        ///< grey level with tone patches, grain, grit and stones
  float crack_zone = 0.f;  ///< cracks show where it exceeds 0.55
  float crack = 0.f;       ///< crack darkening there
};

/// Whether the cracks show at a point of the asphalt (its crack zone noise).
SATLOC_SIM_INLINE bool crack_zone_shows(float crack_zone) { return crack_zone > 0.55f; }

/// The crack darkening of the asphalt, where crack_zone_shows().
SATLOC_SIM_INLINE float asphalt_cracks(double x, double y, double fp, uint32_t s) {
  return cracks(x, y, 1.8, 0.012, fp, s + 18u);
}

/// Asphalt noise: tone patches, fine grain, light and dark grit, cracks. Grit and cracks
/// are what gives FAST/ORB corners on an unmarked road. `s` is the world seed ^ the road's.
SATLOC_SIM_INLINE AsphaltNoise asphalt_noise_uncracked(double x, double y, double fp, uint32_t s) {
  AsphaltNoise a;
  float tone = 0.085f * (1.0f + 0.5f * fbm(x, y, 6.0, 2, fp, s + 11u));
  tone *= 1.0f + 0.8f * fbm(x, y, 0.16, 4, fp, s + 12u);
  float bright = 0.f;
  const float grit = speckles(x, y, 0.022, 0.55, fp, s + 13u, &bright);
  tone *= 1.0f + grit * (1.6f * bright - 0.6f);
  float bright2 = 0.f;
  const float stones = speckles(x + 0.011, y - 0.007, 0.05, 0.25, fp, s + 14u, &bright2);
  a.tone = tone * (1.0f + stones * (2.2f * bright2 - 0.9f));
  a.crack_zone = value_noise(x, y, 9.0, s + 17u);
  return a;
}

/// The whole asphalt noise (crack 0 where the cracks do not show).
SATLOC_SIM_INLINE AsphaltNoise asphalt_noise(double x, double y, double fp, uint32_t s) {
  AsphaltNoise a = asphalt_noise_uncracked(x, y, fp, s);
  a.crack = crack_zone_shows(a.crack_zone) ? asphalt_cracks(x, y, fp, s) : 0.0f;
  return a;
}

/// Asphalt colour from its noise: repair patches, cracks and tyre polish added.
Vec3 asphalt(const RoadNetwork& roads, const RoadHit& hit, const AsphaltNoise& noise, const Footprint& fp,
             uint32_t seed) {
  const Road& road = roads.roads()[hit.road];
  const uint32_t s = seed ^ road.seed;
  float tone = noise.tone;
  // Repair patches: rectangles in road coordinates (darker, fresher asphalt).
  const double ps = std::floor(hit.s * (1.0 / 7.0));
  const float patch = hash_unit(static_cast<int32_t>(ps), road.lanes, s + 15u);
  if (patch < 0.12f) {
    const double u = hit.s - ps * 7.0;
    const double lo = -0.5 * road.width + 3.0 * hash_unit(static_cast<int32_t>(ps), 1, s + 16u);
    const float cover = band_coverage(u, 1.0, 4.5, fp) * band_coverage(hit.offset, lo, lo + 2.2, fp);
    tone *= 1.0f - 0.35f * cover;
  }
  for (const Resurfacing& r : road.resurfaced) {
    const float cover = band_coverage(hit.s, r.s0, r.s1, fp) * band_coverage(hit.offset, r.lo, r.hi, fp);
    tone *= 1.0f + (r.tone - 1.0f) * cover;
  }
  if (crack_zone_shows(noise.crack_zone)) tone *= 1.0f - 0.7f * noise.crack;
  // Tyre polish: slightly lighter bands where wheels run, 0.8 m either side of lane centres.
  const double lane_w = roads.lane_width(hit.road);
  const double in_lane =
      wrap(hit.offset + 0.5 * road.width + 100.0 * lane_w, lane_w, roads.inverse_lane_width(hit.road)) - 0.5 * lane_w;
  const float polish = band_coverage(std::abs(in_lane), 0.55, 1.05, fp);
  tone *= 1.0f + 0.12f * polish;
  return Vec3(tone, tone, tone * 1.04f);
}

/// Coverage of a straight-ahead arrow painted in a lane before a stop line: `from_stop`
/// metres back from the junction, `across` metres from the lane centre. The head (1.2 m
/// long, 0.9 m wide at its base) points at the stop line, which ends 5 m from the
/// junction; the shaft is 3 m long and 0.16 m wide.
float lane_arrow(double from_stop, double across, const Footprint& fp) {
  constexpr double kTip = 5.8, kBase = 7.0, kTail = 10.0;
  const double half_head = 0.45 * std::clamp((from_stop - kTip) / (kBase - kTip), 0.0, 1.0);
  const float head = band_coverage(from_stop, kTip, kBase, fp) * band_coverage(across, -half_head, half_head, fp);
  const float shaft = band_coverage(from_stop, kBase, kTail, fp) * band_coverage(across, -0.08, 0.08, fp);
  return std::max(head, shaft);
}

/// Lane paint coverage in [0, 1]; sets `yellow` for a centre line of a two-way road.
float paint(const RoadNetwork& roads, const RoadHit& hit, double x, double y, const Footprint& fp, uint32_t seed,
            bool* yellow) {
  const Road& road = roads.roads()[hit.road];
  const double length = roads.length(hit.road);
  const double half = 0.5 * road.width;
  const double d = hit.offset;
  float cover = 0.f;
  *yellow = false;
  double dash_s = hit.s;
  for (const PaintChange& change : road.paint_changes) {
    if (hit.s < change.s0 || hit.s >= change.s1) continue;
    if (change.removed) return 0.0f;
    dash_s = hit.s + change.dash_shift;
  }
  if (road.edge_lines) {
    cover = std::max(cover, band_coverage(d, half - 0.35, half - 0.23, fp));
    cover = std::max(cover, band_coverage(d, -half + 0.23, -half + 0.35, fp));
  }
  const double lane_w = roads.lane_width(hit.road);
  for (int k = 1; k < road.lanes; ++k) {
    const double pos = -half + k * lane_w;
    const bool centre = (2 * k == road.lanes);
    if (centre && !road.centre_line) continue;
    const bool dashed = centre ? road.centre_dashed : true;
    float c = band_coverage(d, pos - 0.06, pos + 0.06, fp);
    if (dashed) c *= band_coverage(wrap(dash_s, 12.0), 0.0, 3.0, fp);
    if (c > cover) {
      cover = c;
      *yellow = centre && road.lanes == 2 && road.side == RoadSide::kShoulder;
    }
  }
  // Crosswalk (zebra bars along the road), stop line and lane arrows before each junction
  // end. The traffic arriving at the first point drives towards -s on the left half
  // (offset > 0).
  for (int end = 0; end < 2; ++end) {
    const bool has = end == 0 ? road.crosswalk_start : road.crosswalk_end;
    if (!has) continue;
    const double from_end = (end == 0 ? hit.s : length - hit.s) - (end == 0 ? road.clear_start : road.clear_end);
    if (from_end < -0.1 || from_end > 10.6 || std::abs(d) > half - 0.25) continue;
    const double arriving = end == 0 ? d : -d;
    if (from_end <= 5.5) {
      const float along = band_coverage(from_end, 0.0, 3.0, fp);
      const float bars = band_coverage(wrap(d + half + 100.0, 1.0), 0.0, 0.5, fp);
      cover = std::max(cover, along * bars);
      if (arriving > 0.0) cover = std::max(cover, band_coverage(from_end, 4.6, 5.0, fp));
    } else if (arriving > 0.0 && road.lanes % 2 == 0) {
      // Lanes of the arriving half start at the centre line when the lane count is even.
      const double across = wrap(arriving, lane_w, roads.inverse_lane_width(hit.road)) - 0.5 * lane_w;
      cover = std::max(cover, lane_arrow(from_end, across, fp));
    }
  }
  if (cover <= 0.0f) return 0.0f;  // most road pixels: skip the wear noise
  // Worn paint: paint is missing where low-frequency noise falls under the wear level.
  const float wear = value_noise(x, y, 0.35, seed + 31u) * 0.7f + value_noise(x, y, 0.07, seed + 32u) * 0.3f;
  const float keep = std::clamp((wear - road.paint_wear * 0.8f) * 6.0f, 0.0f, 1.0f);
  return cover * keep;
}

SATLOC_SIM_INLINE Vec3 grass(double x, double y, double fp, uint32_t seed) {
  const float field = value_noise(x, y, 25.0, seed + 41u);
  Vec3 c = mix(Vec3(0.045f, 0.085f, 0.025f), Vec3(0.09f, 0.11f, 0.04f), field);
  const float dirt = std::clamp((value_noise(x, y, 7.0, seed + 42u) - 0.62f) * 5.0f, 0.f, 1.f);
  c = mix(c, Vec3(0.14f, 0.10f, 0.065f), dirt);
  c *= 1.0f + 0.9f * fbm(x, y, 0.5, 4, fp, seed + 43u);
  float b = 0.f;
  const float blades = speckles(x, y, 0.03, 0.7, fp, seed + 44u, &b);
  c *= 1.0f + blades * (1.4f * b - 0.7f);
  return c;
}

SATLOC_SIM_INLINE Vec3 gravel(double x, double y, double fp, uint32_t seed) {
  Vec3 c(0.17f, 0.15f, 0.12f);
  c *= 1.0f + 0.6f * fbm(x, y, 0.3, 4, fp, seed + 51u);
  float b = 0.f;
  const float stones = speckles(x, y, 0.045, 0.85, fp, seed + 52u, &b);
  c *= 1.0f + stones * (1.8f * b - 0.8f);
  return c;
}

/// The noise part of concrete (slab joints come from the road coordinates).
SATLOC_SIM_INLINE Vec3 concrete_noise(double x, double y, double fp, uint32_t seed) {
  Vec3 c(0.30f, 0.29f, 0.27f);
  c *= 1.0f + 0.5f * fbm(x, y, 0.4, 5, fp, seed + 61u);
  float b = 0.f;
  c *= 1.0f + 0.5f * speckles(x, y, 0.02, 0.4, fp, seed + 62u, &b) * (b - 0.5f);
  return c;
}

Vec3 concrete(const RoadHit& hit, double across, const Vec3& noise, const Footprint& fp) {
  // Slab joints every 1.5 m along the road and along the middle of the walk.
  const float joint = std::max(band_coverage(wrap(hit.s + 1000.0, 1.5), 0.0, 0.012, fp),
                               band_coverage(across, 0.99, 1.0, fp));
  return noise * (1.0f - 0.6f * joint);
}

/// Which textures a ground point needs (bits), and their values there.
enum : uint8_t { kGrass = 1, kGravel = 2, kAsphalt = 4, kConcrete = 8 };
struct Textures {
  Vec3 grass, gravel, concrete;
  AsphaltNoise asphalt;
};

uint8_t textures_needed(const RoadNetwork& roads, const RoadHit& hit) {
  if (hit.road < 0) return kGrass;
  const Road& road = roads.roads()[hit.road];
  const double beyond = hit.distance - 0.5 * road.width;
  if (beyond < 0.0) return kAsphalt;
  if (road.side == RoadSide::kCurb) return beyond < 0.18 + road.sidewalk_m ? kConcrete : kGrass;
  return beyond < road.shoulder_m ? kAsphalt | kGravel : kGravel | kGrass;
}

uint32_t asphalt_seed(const RoadNetwork& roads, const RoadHit& hit, uint32_t seed) {
  return hit.road < 0 ? seed : seed ^ roads.roads()[hit.road].seed;
}

/// The albedo from the textures of the point: the layout of asphalt, paint, curb,
/// sidewalk, shoulder and grass across the road.
SurfaceSample compose(const RoadNetwork& roads, const RoadHit& hit, const Textures& tex, double x, double y,
                      const Footprint& footprint, uint32_t seed) {
  SurfaceSample out;
  if (hit.road < 0) {
    out.albedo = tex.grass;
    return out;
  }
  const Road& road = roads.roads()[hit.road];
  const double half = 0.5 * road.width;
  const double beyond = hit.distance - half;  // metres beyond the asphalt edge
  if (beyond < 0.0) {
    out.label = kLabelRoad;
    Vec3 c = asphalt(roads, hit, tex.asphalt, footprint, seed);
    if (hit.second_road < 0) {  // no paint where two roads overlap (junctions)
      bool yellow = false;
      const float p = paint(roads, hit, x, y, footprint, seed, &yellow);
      const Vec3 colour = yellow ? Vec3(0.62f, 0.45f, 0.08f) : Vec3(0.68f, 0.68f, 0.66f);
      c = mix(c, colour, p);
    }
    out.albedo = c;
    return out;
  }
  if (road.side == RoadSide::kCurb) {
    if (beyond < 0.18) {
      const float gutter = band_coverage(beyond, 0.0, 0.03, footprint);
      out.albedo = concrete(hit, beyond, tex.concrete, footprint) * (1.15f - 0.7f * gutter);
    } else if (beyond < 0.18 + road.sidewalk_m) {
      out.albedo = concrete(hit, (beyond - 0.18) / std::max(0.1, road.sidewalk_m) * 2.0, tex.concrete, footprint);
    } else {
      out.albedo = tex.grass;
    }
    return out;
  }
  if (beyond < road.shoulder_m) {
    // Ragged asphalt edge blending into the gravel.
    const float ragged = value_noise(x, y, 0.25, seed + 71u);
    const float t = std::clamp(static_cast<float>(beyond / 0.25) - ragged, 0.f, 1.f);
    out.albedo = mix(asphalt(roads, hit, tex.asphalt, footprint, seed) * 0.9f, tex.gravel, t);
    return out;
  }
  const float t = std::clamp(static_cast<float>((beyond - road.shoulder_m) / 0.8), 0.f, 1.f);
  out.albedo = mix(tex.gravel, tex.grass, t);
  return out;
}

// The texture noise of many points, in loops that the compiler vectorizes. The AVX2
// clone is chosen at run time where the CPU has it (the same results: no FMA, IEEE
// operations in the same order), so the build stays portable.
#define SATLOC_SIM_CLONES __attribute__((target_clones("avx2", "default")))

/// The points of a texture, written by index into arrays kept at the row's size (no
/// push_back per array and point).
struct Points {
  std::vector<int> index;
  std::vector<double> x, y, fp;
  std::vector<uint32_t> seed;
  int n = 0;
  /// Empties the list, with room for `count` points.
  void reset(int count) {
    n = 0;
    const auto c = static_cast<size_t>(count);
    if (index.size() < c) index.resize(c), x.resize(c), y.resize(c), fp.resize(c), seed.resize(c);
  }
  void add(int i, double px, double py, double pf, uint32_t s) {
    index[n] = i, x[n] = px, y[n] = py, fp[n] = pf, seed[n] = s;
    ++n;
  }
  int size() const { return n; }
};

SATLOC_SIM_CLONES void grass_kernel(int n, const double* x, const double* y, const double* fp, uint32_t seed,
                                    float* rgb) {
  for (int i = 0; i < n; ++i) {
    const Vec3 c = grass(x[i], y[i], fp[i], seed);
    rgb[3 * i] = c[0], rgb[3 * i + 1] = c[1], rgb[3 * i + 2] = c[2];
  }
}

SATLOC_SIM_CLONES void gravel_kernel(int n, const double* x, const double* y, const double* fp, uint32_t seed,
                                     float* rgb) {
  for (int i = 0; i < n; ++i) {
    const Vec3 c = gravel(x[i], y[i], fp[i], seed);
    rgb[3 * i] = c[0], rgb[3 * i + 1] = c[1], rgb[3 * i + 2] = c[2];
  }
}

SATLOC_SIM_CLONES void concrete_kernel(int n, const double* x, const double* y, const double* fp, uint32_t seed,
                                       float* rgb) {
  for (int i = 0; i < n; ++i) {
    const Vec3 c = concrete_noise(x[i], y[i], fp[i], seed);
    rgb[3 * i] = c[0], rgb[3 * i + 1] = c[1], rgb[3 * i + 2] = c[2];
  }
}

/// asphalt_noise() of `n` points without the cracks (crack = 0): asphalt_crack_kernel()
/// adds them where they show (crack_zone_shows()), in a loop over those points only.
SATLOC_SIM_CLONES void asphalt_kernel(int n, const double* x, const double* y, const double* fp,
                                      const uint32_t* seed, float* out) {
  for (int i = 0; i < n; ++i) {
    const AsphaltNoise a = asphalt_noise_uncracked(x[i], y[i], fp[i], seed[i]);
    out[3 * i] = a.tone, out[3 * i + 1] = a.crack_zone, out[3 * i + 2] = 0.0f;
  }
}

SATLOC_SIM_CLONES void asphalt_crack_kernel(int n, const double* x, const double* y, const double* fp,
                                            const uint32_t* seed, float* out) {
  for (int i = 0; i < n; ++i) out[i] = asphalt_cracks(x[i], y[i], fp[i], seed[i]);
}

}  // namespace

SurfaceSample ground_albedo(const RoadNetwork& roads, double x, double y, double footprint, uint32_t seed) {
  const RoadHit hit = roads.nearest(x, y);
  const uint8_t need = textures_needed(roads, hit);
  Textures tex;
  if (need & kGrass) tex.grass = grass(x, y, footprint, seed);
  if (need & kGravel) tex.gravel = gravel(x, y, footprint, seed);
  if (need & kConcrete) tex.concrete = concrete_noise(x, y, footprint, seed);
  if (need & kAsphalt) tex.asphalt = asphalt_noise(x, y, footprint, asphalt_seed(roads, hit, seed));
  return compose(roads, hit, tex, x, y, Footprint(footprint), seed);
}

void ground_albedo_batch(const RoadNetwork& roads, int n, const double* x, const double* y, const double* footprint,
                         uint32_t seed, SurfaceSample* out) {
  // Buffers kept per thread across calls, on the heap: each use of a thread_local object
  // of a shared library is a call to __tls_get_addr (2 % of the render), of a pointer
  // loaded once from one, not.
  struct Buffers {
    std::vector<RoadHit> hits;
    std::vector<Textures> tex;
    Points grass_pts, gravel_pts, concrete_pts, asphalt_pts, cracked_pts;
    std::vector<float> values;
    std::vector<double> inverse_fp;
  };
  thread_local std::unique_ptr<Buffers> thread_buffers;
  if (!thread_buffers) thread_buffers = std::make_unique<Buffers>();
  Buffers& b = *thread_buffers;
  std::vector<RoadHit>& hits = b.hits;
  std::vector<Textures>& tex = b.tex;
  Points &grass_pts = b.grass_pts, &gravel_pts = b.gravel_pts, &concrete_pts = b.concrete_pts,
         &asphalt_pts = b.asphalt_pts;
  std::vector<float>& values = b.values;
  hits.resize(static_cast<size_t>(n));
  tex.resize(static_cast<size_t>(n));
  for (Points* p : {&grass_pts, &gravel_pts, &concrete_pts, &asphalt_pts}) p->reset(n);
  for (int i = 0; i < n; ++i) {
    hits[i] = roads.nearest(x[i], y[i]);
    const uint8_t need = textures_needed(roads, hits[i]);
    if (need & kGrass) grass_pts.add(i, x[i], y[i], footprint[i], seed);
    if (need & kGravel) gravel_pts.add(i, x[i], y[i], footprint[i], seed);
    if (need & kConcrete) concrete_pts.add(i, x[i], y[i], footprint[i], seed);
    if (need & kAsphalt) asphalt_pts.add(i, x[i], y[i], footprint[i], asphalt_seed(roads, hits[i], seed));
  }
  auto run = [&](const Points& p, auto kernel, auto store) {
    values.resize(3 * static_cast<size_t>(p.size()));
    kernel(p);
    for (int k = 0; k < p.size(); ++k) store(&tex[p.index[k]], &values[3 * static_cast<size_t>(k)]);
  };
  run(grass_pts, [&](const Points& p) { grass_kernel(p.size(), p.x.data(), p.y.data(), p.fp.data(), seed, values.data()); },
      [](Textures* t, const float* v) { t->grass = Vec3(v[0], v[1], v[2]); });
  run(gravel_pts, [&](const Points& p) { gravel_kernel(p.size(), p.x.data(), p.y.data(), p.fp.data(), seed, values.data()); },
      [](Textures* t, const float* v) { t->gravel = Vec3(v[0], v[1], v[2]); });
  run(concrete_pts,
      [&](const Points& p) { concrete_kernel(p.size(), p.x.data(), p.y.data(), p.fp.data(), seed, values.data()); },
      [](Textures* t, const float* v) { t->concrete = Vec3(v[0], v[1], v[2]); });
  run(asphalt_pts,
      [&](const Points& p) { asphalt_kernel(p.size(), p.x.data(), p.y.data(), p.fp.data(), p.seed.data(), values.data()); },
      [](Textures* t, const float* v) { t->asphalt = AsphaltNoise{v[0], v[1], v[2]}; });
  Points& cracked = b.cracked_pts;
  cracked.reset(asphalt_pts.size());
  for (int k = 0; k < asphalt_pts.size(); ++k)
    if (crack_zone_shows(values[3 * static_cast<size_t>(k) + 1]))
      cracked.add(asphalt_pts.index[k], asphalt_pts.x[k], asphalt_pts.y[k], asphalt_pts.fp[k], asphalt_pts.seed[k]);
  values.resize(static_cast<size_t>(cracked.size()));
  asphalt_crack_kernel(cracked.size(), cracked.x.data(), cracked.y.data(), cracked.fp.data(), cracked.seed.data(),
                       values.data());
  for (int k = 0; k < cracked.size(); ++k) tex[cracked.index[k]].asphalt.crack = values[k];
  // The footprints' reciprocals in a loop that vectorizes (the quotients of Footprint's).
  b.inverse_fp.resize(static_cast<size_t>(n));
  double* inverse = b.inverse_fp.data();
  for (int i = 0; i < n; ++i) inverse[i] = 1.0 / footprint[i];
  for (int i = 0; i < n; ++i)
    out[i] = compose(roads, hits[i], tex[i], x[i], y[i], Footprint(footprint[i], inverse[i]), seed);
}

}  // namespace satloc::sim
