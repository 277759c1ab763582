#include "satloc/sim/primitives.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "satloc/sim/noise.h"

namespace satloc::sim {

using Eigen::Vector3d;
using Eigen::Vector3f;

std::vector<Primitive> primitives_from_rows(const double* rows, int count) {
  std::vector<Primitive> out;
  out.reserve(static_cast<size_t>(std::max(0, count)));
  for (int i = 0; i < count; ++i) {
    const double* r = rows + static_cast<size_t>(i) * kPrimitiveColumns;
    Primitive p;
    const int shape = static_cast<int>(r[0]);
    const int material = static_cast<int>(r[11]);
    if (shape < 0 || shape > 2)
      throw std::invalid_argument("primitive row " + std::to_string(i) + ": unknown shape " + std::to_string(shape));
    if (material < 0 || material > 7)
      throw std::invalid_argument("primitive row " + std::to_string(i) + ": unknown material " +
                                  std::to_string(material));
    if (!(r[5] > 0.0 && r[6] > 0.0 && r[7] > 0.0))
      throw std::invalid_argument("primitive row " + std::to_string(i) + ": half sizes must be positive");
    p.shape = static_cast<Shape>(shape);
    p.centre = Vector3d(r[1], r[2], r[3]);
    p.set_yaw(r[4]);
    p.half = Vector3d(r[5], r[6], r[7]);
    p.colour = Vector3f(static_cast<float>(r[8]), static_cast<float>(r[9]), static_cast<float>(r[10]));
    p.material = static_cast<Material>(material);
    p.seed = static_cast<uint32_t>(r[12]);
    p.label = static_cast<uint8_t>(r[13]);
    out.push_back(p);
  }
  return out;
}

void Primitive::set_yaw(double y) {
  yaw = y;
  cos_yaw = std::cos(y);
  sin_yaw = std::sin(y);
}

double horizontal_radius(const Primitive& p) {
  if (p.shape == Shape::kBox) return std::hypot(p.half.x(), p.half.y());
  return std::max(p.half.x(), p.half.y());
}

double bounding_radius(const Primitive& p) {
  const Vector3d& h = p.half;
  switch (p.shape) {
    case Shape::kBox: return h.norm();
    case Shape::kCylinder: return std::hypot(h.x(), h.z());
    case Shape::kEllipsoid: return h.maxCoeff();
  }
  return h.norm();
}

namespace {

Vector3d to_world_dir(const Primitive& p, const Vector3d& n) {
  const double c = p.cos_yaw, s = p.sin_yaw;
  return Vector3d(c * n.x() - s * n.y(), s * n.x() + c * n.y(), n.z());
}

bool hit_box(const Vector3d& o, const Vector3d& d, const Vector3d& h, double t_min, double t_max, double* t,
             Vector3d* n) {
  double t0 = t_min, t1 = t_max;
  int axis = -1;
  double sign = 0.0;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) {
      if (std::abs(o[a]) > h[a]) return false;
      continue;
    }
    const double inv = 1.0 / d[a];  // one division for both slab planes
    double ta = (-h[a] - o[a]) * inv;
    double tb = (h[a] - o[a]) * inv;
    double s = -1.0;
    if (ta > tb) {
      std::swap(ta, tb);
      s = 1.0;
    }
    if (ta > t0) {
      t0 = ta;
      axis = a;
      sign = s;
    }
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  if (axis < 0) return false;  // origin inside the box: not visible from here
  *t = t0;
  *n = Vector3d::Zero();
  (*n)[axis] = sign;
  return true;
}

bool hit_cylinder(const Vector3d& o, const Vector3d& d, const Vector3d& h, double t_min, double t_max,
                  double* t, Vector3d* n) {
  const double r = h.x();
  const double a = d.x() * d.x() + d.y() * d.y();
  double best = t_max;
  bool found = false;
  if (a > 1e-12) {
    const double b = 2.0 * (o.x() * d.x() + o.y() * d.y());
    const double c = o.x() * o.x() + o.y() * o.y() - r * r;
    const double disc = b * b - 4 * a * c;
    if (disc >= 0.0) {
      const double tc = (-b - std::sqrt(disc)) / (2 * a);
      const double z = o.z() + tc * d.z();
      if (tc > t_min && tc < best && std::abs(z) <= h.z()) {
        best = tc;
        *n = Vector3d(o.x() + tc * d.x(), o.y() + tc * d.y(), 0.0) / r;
        found = true;
      }
    }
  }
  if (std::abs(d.z()) > 1e-12) {
    for (double cap : {h.z(), -h.z()}) {
      const double tc = (cap - o.z()) / d.z();
      const double x = o.x() + tc * d.x(), y = o.y() + tc * d.y();
      if (tc > t_min && tc < best && x * x + y * y <= r * r && (o.z() - cap) * cap > 0.0) {
        best = tc;
        *n = Vector3d(0, 0, cap > 0 ? 1.0 : -1.0);
        found = true;
      }
    }
  }
  if (found) *t = best;
  return found;
}

bool hit_ellipsoid(const Vector3d& o, const Vector3d& d, const Vector3d& h, double t_min, double t_max,
                   double* t, Vector3d* n) {
  const Vector3d inv_h = h.cwiseInverse();  // three divisions, not six
  const Vector3d os = o.cwiseProduct(inv_h), ds = d.cwiseProduct(inv_h);
  const double a = ds.squaredNorm();
  const double b = 2.0 * os.dot(ds);
  const double c = os.squaredNorm() - 1.0;
  const double disc = b * b - 4 * a * c;
  if (disc < 0.0 || c < 0.0) return false;
  const double tc = (-b - std::sqrt(disc)) / (2 * a);
  if (tc <= t_min || tc >= t_max) return false;
  *t = tc;
  const Vector3d x = o + tc * d;
  *n = x.cwiseQuotient(h.cwiseProduct(h)).normalized();
  return true;
}

// Inlined into the vectorized loops of primitive_albedo_batch().
#define SATLOC_SIM_INLINE inline __attribute__((always_inline))

/// Value noise on a 3D surface point: two 2D lookups on skewed planes, so that walls of
/// any orientation and horizontal faces all get texture.
SATLOC_SIM_INLINE float surface_noise(double x, double y, double z, double wavelength, double fp, int octaves,
                                      uint32_t seed) {
  return 0.5f * (fbm(x + 0.61 * z, y + 1.37 * z, wavelength, octaves, fp, seed) +
                 fbm(y - 0.83 * z + 31.7, x + 1.11 * z - 7.3, wavelength, octaves, fp, seed + 5u));
}

float surface_noise(const Vector3d& x, double wavelength, double fp, int octaves, uint32_t seed) {
  return surface_noise(x.x(), x.y(), x.z(), wavelength, fp, octaves, seed);
}

/// The foliage's two noise factors: leaf brightness and the darkening of the holes.
SATLOC_SIM_INLINE void leaves_noise(double x, double y, double z, double fp, uint32_t seed, float* leaf,
                                    float* shade) {
  float b = 0.f;
  const float holes = speckles(x + 0.4 * z, y - 0.6 * z, 0.12, 0.55, fp, seed, &b);
  *leaf = 1.0f + 1.1f * surface_noise(x, y, z, 0.35, fp, 4, seed + 1u);
  *shade = 1.0f - 0.75f * holes * b;
}

Vector3f facade(const Primitive& p, const Vector3d& x, const Vector3d& n, double fp) {
  Vector3f c = p.colour * (1.0f + 0.5f * surface_noise(x, 0.5, fp, 5, p.seed));
  if (n.z() > 0.5) {  // roof: dark gravel with vents
    float b = 0.f;
    const float g = speckles(x.x(), x.y(), 0.08, 0.6, fp, p.seed + 3u, &b);
    return Vector3f(0.12f, 0.11f, 0.10f) * (1.0f + 0.6f * surface_noise(x, 1.5, fp, 4, p.seed + 9u)) *
           (1.0f + g * (b - 0.5f));
  }
  if (std::abs(n.z()) > 0.5) return c;
  const double cy = p.cos_yaw, sy = p.sin_yaw;
  const Vector3d r = x - p.centre;
  const double lx = cy * r.x() + sy * r.y(), ly = -sy * r.x() + cy * r.y();
  const Vector3d ln(cy * n.x() + sy * n.y(), -sy * n.x() + cy * n.y(), 0.0);
  const double u = std::abs(ln.x()) > std::abs(ln.y()) ? ly : lx;  // along the wall
  const double z = x.z() - (p.centre.z() - p.half.z());                 // above the wall's base
  const double cell = 2.7;
  const double fu = wrap(u + 1000.0 * cell, cell);
  const double fz = wrap(z, 3.1);
  const Footprint f(fp);
  const float window = band_coverage(fu, 0.7, 2.0, f) * band_coverage(fz, 0.9, 2.3, f) *
                       (z > 0.5 && z < 2.0 * p.half.z() - 0.6 ? 1.0f : 0.0f);
  const float frame = band_coverage(fu, 0.62, 0.7, f) + band_coverage(fu, 2.0, 2.08, f);
  const float glass = 0.04f + 0.1f * value_noise(u, z, 1.7, p.seed + 4u);
  c = c * (1.0f - 0.5f * std::min(1.0f, frame * band_coverage(fz, 0.9, 2.3, f)));
  return c * (1.0f - window) + Vector3f(glass, glass * 1.1f, glass * 1.3f) * window;
}

}  // namespace

Vector3d local_point(const Primitive& p, const Vector3d& x) {
  const double c = p.cos_yaw, s = p.sin_yaw;
  const Vector3d r = x - p.centre;
  return Vector3d(c * r.x() + s * r.y(), -s * r.x() + c * r.y(), r.z());
}

bool intersect(const Primitive& p, const Vector3d& o, const Vector3d& d, double t_min, double t_max, double* t,
               Vector3d* normal) {
  return intersect_from(p, local_point(p, o), d, t_min, t_max, t, normal);
}

bool intersect_from(const Primitive& p, const Vector3d& lo, const Vector3d& d, double t_min, double t_max, double* t,
                    Vector3d* normal) {
  // The direction turned into the solid's frame (as local_point() turns a point, without the shift).
  const double c = p.cos_yaw, s = p.sin_yaw;
  const Vector3d ld(c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z());
  Vector3d ln;
  bool hit = false;
  switch (p.shape) {
    case Shape::kBox: hit = hit_box(lo, ld, p.half, t_min, t_max, t, &ln); break;
    case Shape::kCylinder: hit = hit_cylinder(lo, ld, p.half, t_min, t_max, t, &ln); break;
    case Shape::kEllipsoid: hit = hit_ellipsoid(lo, ld, p.half, t_min, t_max, t, &ln); break;
  }
  if (hit) *normal = to_world_dir(p, ln);
  return hit;
}

Vector3f primitive_albedo(const Primitive& p, const Vector3d& x, const Vector3d& n, double fp) {
  switch (p.material) {
    case Material::kLeaves: {
      float leaf, shade;
      leaves_noise(x.x(), x.y(), x.z(), fp, p.seed, &leaf, &shade);
      return p.colour * leaf * shade;
    }
    case Material::kBark: {
      const float stripes = fbm(std::atan2(x.y() - p.centre.y(), x.x() - p.centre.x()) * 0.3, x.z(), 0.12, 3,
                                fp, p.seed);
      return p.colour * (1.0f + 0.9f * stripes);
    }
    case Material::kFacade: return facade(p, x, n, fp);
    case Material::kGlass: return Vector3f(0.03f, 0.035f, 0.045f) * (1.0f + 0.6f * surface_noise(x, 0.6, fp, 2, p.seed));
    case Material::kRubber: return Vector3f(0.02f, 0.02f, 0.02f);
    case Material::kMetal: return p.colour * (1.0f + 0.3f * surface_noise(x, 0.2, fp, 3, p.seed));
    case Material::kSign: {
      const double r = std::max({std::abs(x.x() - p.centre.x()), std::abs(x.y() - p.centre.y()),
                                 std::abs(x.z() - p.centre.z())});
      const double inner = std::max(p.half.x(), p.half.y()) * 0.8;
      return r > inner ? Vector3f(0.75f, 0.75f, 0.75f) : p.colour;
    }
    case Material::kPaint:
    default: return p.colour * (1.0f + 0.15f * surface_noise(x, 0.3, fp, 3, p.seed));
  }
}

}  // namespace satloc::sim

namespace satloc::sim {
namespace {

// The noise of many points in loops that vectorize; the AVX2 clone is chosen at run time
// where the CPU has it (the same values: no FMA, IEEE operations in the same order).
#define SATLOC_SIM_CLONES __attribute__((target_clones("avx2", "default")))

/// Points of one material, gathered for a kernel.
struct MaterialPoints {
  std::vector<int> index;
  std::vector<double> x, y, z, fp;
  std::vector<uint32_t> seed;
  std::vector<float> a, b;  ///< the kernel's results
  void clear() { index.clear(), x.clear(), y.clear(), z.clear(), fp.clear(), seed.clear(); }
  int size() const { return static_cast<int>(index.size()); }
};

SATLOC_SIM_CLONES void leaves_kernel(int n, const double* x, const double* y, const double* z, const double* fp,
                                     const uint32_t* seed, float* leaf, float* shade) {
  for (int i = 0; i < n; ++i) leaves_noise(x[i], y[i], z[i], fp[i], seed[i], &leaf[i], &shade[i]);
}

SATLOC_SIM_CLONES void paint_kernel(int n, const double* x, const double* y, const double* z, const double* fp,
                                    const uint32_t* seed, float* out) {
  for (int i = 0; i < n; ++i) out[i] = surface_noise(x[i], y[i], z[i], 0.3, fp[i], 3, seed[i]);
}

SATLOC_SIM_CLONES void metal_kernel(int n, const double* x, const double* y, const double* z, const double* fp,
                                    const uint32_t* seed, float* out) {
  for (int i = 0; i < n; ++i) out[i] = surface_noise(x[i], y[i], z[i], 0.2, fp[i], 3, seed[i]);
}

SATLOC_SIM_CLONES void glass_kernel(int n, const double* x, const double* y, const double* z, const double* fp,
                                    const uint32_t* seed, float* out) {
  for (int i = 0; i < n; ++i) out[i] = surface_noise(x[i], y[i], z[i], 0.6, fp[i], 2, seed[i]);
}

}  // namespace

void primitive_albedo_batch(int n, const Primitive* const* prims, const Vector3d* x, const Vector3d* normal,
                            const double* footprint, Vector3f* out) {
  // Per thread across calls, on the heap (see ground_albedo_batch()).
  thread_local std::unique_ptr<std::array<MaterialPoints, 4>> thread_points;
  if (!thread_points) thread_points = std::make_unique<std::array<MaterialPoints, 4>>();
  auto& groups = *thread_points;  // leaves, paint, metal, glass
  for (MaterialPoints& g : groups) g.clear();
  for (int i = 0; i < n; ++i) {
    const Material m = prims[i]->material;
    const int group = m == Material::kLeaves ? 0 : m == Material::kPaint ? 1 : m == Material::kMetal ? 2
                                                 : m == Material::kGlass ? 3 : -1;
    if (group < 0) {
      out[i] = primitive_albedo(*prims[i], x[i], normal[i], footprint[i]);
      continue;
    }
    MaterialPoints& g = groups[static_cast<size_t>(group)];
    g.index.push_back(i), g.x.push_back(x[i].x()), g.y.push_back(x[i].y()), g.z.push_back(x[i].z());
    g.fp.push_back(footprint[i]), g.seed.push_back(prims[i]->seed);
  }
  for (size_t k = 0; k < groups.size(); ++k) {
    MaterialPoints& g = groups[k];
    g.a.resize(static_cast<size_t>(g.size()));
    g.b.resize(static_cast<size_t>(g.size()));
    const double *gx = g.x.data(), *gy = g.y.data(), *gz = g.z.data(), *gf = g.fp.data();
    if (k == 0) leaves_kernel(g.size(), gx, gy, gz, gf, g.seed.data(), g.a.data(), g.b.data());
    if (k == 1) paint_kernel(g.size(), gx, gy, gz, gf, g.seed.data(), g.a.data());
    if (k == 2) metal_kernel(g.size(), gx, gy, gz, gf, g.seed.data(), g.a.data());
    if (k == 3) glass_kernel(g.size(), gx, gy, gz, gf, g.seed.data(), g.a.data());
    // The albedo from the noise, as primitive_albedo() composes it.
    for (int j = 0; j < g.size(); ++j) {
      const int i = g.index[static_cast<size_t>(j)];
      const Primitive& p = *prims[i];
      const float a = g.a[static_cast<size_t>(j)];
      if (k == 0) out[i] = p.colour * a * g.b[static_cast<size_t>(j)];
      if (k == 1) out[i] = p.colour * (1.0f + 0.15f * a);
      if (k == 2) out[i] = p.colour * (1.0f + 0.3f * a);
      if (k == 3) out[i] = Vector3f(0.03f, 0.035f, 0.045f) * (1.0f + 0.6f * a);
    }
  }
}

}  // namespace satloc::sim
