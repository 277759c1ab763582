// The simulator's vectorized paths against the scalar code they replaced or batch: the
// same bits at every point (every dataset was rendered with the scalar code).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "satloc/sim/ground.h"
#include "satloc/sim/primitives.h"

using satloc::sim::Terrain;

namespace {

/// The scalar terrain as it was: the waves drawn as Terrain's constructor draws them,
/// one sin/cos (quadrant reduction, Taylor polynomials, a switch) per wave.
struct ScalarTerrain {
  double amplitude;
  double kx[3], ky[3], phase[3], weight[3];

  ScalarTerrain(double amplitude_m, double wavelength_m, uint32_t seed) : amplitude(amplitude_m) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> angle(0.0, 2.0 * M_PI);
    std::uniform_real_distribution<double> scale(0.7, 1.4);
    double total = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double a = angle(rng);
      const double k = 2.0 * M_PI / (wavelength_m * scale(rng));
      kx[i] = std::cos(a) * k;
      ky[i] = std::sin(a) * k;
      phase[i] = angle(rng);
      weight[i] = 1.0 / (1.0 + i);
      total += weight[i];
    }
    for (double& w : weight) w /= total;
  }

  static void sincos(double x, double* s, double* c) {
    const double k = std::nearbyint(x * (2.0 / M_PI));
    const double r = (x - k * 1.57079632673412561417) - k * 6.07710050650619224932e-11;
    const double r2 = r * r;
    const double sr = r * (1.0 + r2 * (-1.0 / 6 + r2 * (1.0 / 120 + r2 * (-1.0 / 5040 + r2 * (1.0 / 362880 -
                                                                                          r2 / 39916800.0)))));
    const double cr = 1.0 + r2 * (-0.5 + r2 * (1.0 / 24 + r2 * (-1.0 / 720 + r2 * (1.0 / 40320 - r2 / 3628800.0))));
    switch (static_cast<int64_t>(k) & 3) {
      case 0: *s = sr; *c = cr; break;
      case 1: *s = cr; *c = -sr; break;
      case 2: *s = -sr; *c = -cr; break;
      default: *s = -cr; *c = sr; break;
    }
  }

  double height_gradient(double x, double y, double* gx, double* gy) const {
    double z = 0.0;
    *gx = *gy = 0.0;
    for (int i = 0; i < 3; ++i) {
      double s, c;
      sincos(kx[i] * x + ky[i] * y + phase[i], &s, &c);
      z += weight[i] * s;
      const double f = amplitude * weight[i] * c;
      *gx += f * kx[i];
      *gy += f * ky[i];
    }
    return amplitude * z;
  }
};

}  // namespace

TEST(SimTerrain, VectorHeightAndGradientHaveTheBitsOfTheScalarOnes) {
  for (uint32_t seed : {1u, 4u, 77u}) {
    const Terrain terrain(3.0 + seed, 150.0 + 10.0 * seed, seed);
    const ScalarTerrain ref(3.0 + seed, 150.0 + 10.0 * seed, seed);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> coord(-6000.0, 6000.0);
    for (int i = 0; i < 100000; ++i) {
      // Points up to 6 km out, and every 7th near the origin (small arguments).
      const double x = i % 7 == 0 ? coord(rng) * 1e-3 : coord(rng);
      const double y = coord(rng);
      Eigen::Vector2d g;
      const double z = terrain.height_gradient(x, y, &g);
      double gx, gy;
      const double z_ref = ref.height_gradient(x, y, &gx, &gy);
      ASSERT_EQ(z, z_ref) << "seed " << seed << " at (" << x << ", " << y << ")";
      ASSERT_EQ(g.x(), gx) << "seed " << seed << " at (" << x << ", " << y << ")";
      ASSERT_EQ(g.y(), gy) << "seed " << seed << " at (" << x << ", " << y << ")";
    }
  }
}

TEST(SimPrimitives, AlbedoBatchGivesTheAlbedoOfEachPoint) {
  using satloc::sim::Material;
  using satloc::sim::Primitive;
  using satloc::sim::Shape;
  std::vector<Primitive> prims;
  for (int m = 0; m <= 7; ++m)
    for (int k = 0; k < 3; ++k) {
      Primitive p;
      p.shape = Shape::kBox;
      p.centre = Eigen::Vector3d(10.0 * m, -5.0 * k, 3.0);
      p.set_yaw(0.3 * k + 0.1 * m);
      p.half = Eigen::Vector3d(2.0, 1.5, 3.0);
      p.colour = Eigen::Vector3f(0.2f + 0.05f * k, 0.4f, 0.3f);
      p.material = static_cast<Material>(m);
      p.seed = 100u * m + k;
      prims.push_back(p);
    }
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> off(-3.0, 3.0), fp(0.0005, 0.5);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(prims.size()) - 1), face(0, 5);
  const int n = 20000;
  std::vector<const Primitive*> which(n);
  std::vector<Eigen::Vector3d> x(n), normal(n);
  std::vector<double> footprint(n);
  for (int i = 0; i < n; ++i) {
    which[i] = &prims[static_cast<size_t>(pick(rng))];
    x[i] = which[i]->centre + Eigen::Vector3d(off(rng), off(rng), off(rng));
    Eigen::Vector3d nrm = Eigen::Vector3d::Zero();
    const int f = face(rng);
    nrm[f / 2] = f % 2 ? 1.0 : -1.0;  // walls, roofs and undersides
    normal[i] = nrm;
    footprint[i] = fp(rng);
  }
  std::vector<Eigen::Vector3f> out(n);
  satloc::sim::primitive_albedo_batch(n, which.data(), x.data(), normal.data(), footprint.data(), out.data());
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f ref = satloc::sim::primitive_albedo(*which[i], x[i], normal[i], footprint[i]);
    for (int ch = 0; ch < 3; ++ch)
      ASSERT_EQ(out[i][ch], ref[ch]) << "point " << i << " material " << static_cast<int>(which[i]->material);
  }
  // Textured materials vary between points (the comparison is not of constants).
  EXPECT_NE(out[0], out[1]);
}

// The renderer skips intersect() for rays that miss a sphere of bounding_radius() about the
// centre: every hit of 100000 random rays on random solids lies within that radius, and the
// radius is the one of the solid's farthest point (corner, rim, longest axis). The renderer's
// intersect_from() gives what intersect() gives.
TEST(SimPrimitives, BoundingRadiusHoldsEveryHit) {
  using satloc::sim::Primitive;
  using satloc::sim::Shape;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(-1.0, 1.0), size(0.05, 6.0);
  Primitive p;
  p.half = Eigen::Vector3d(3.0, 4.0, 12.0);
  EXPECT_DOUBLE_EQ(satloc::sim::bounding_radius(p), 13.0);
  p.shape = Shape::kCylinder;
  EXPECT_DOUBLE_EQ(satloc::sim::bounding_radius(p), std::hypot(3.0, 12.0));
  p.shape = Shape::kEllipsoid;
  EXPECT_DOUBLE_EQ(satloc::sim::bounding_radius(p), 12.0);
  int hits = 0;
  for (int i = 0; i < 100000; ++i) {
    p.shape = static_cast<Shape>(i % 3);
    p.centre = Eigen::Vector3d(10 * unit(rng), 10 * unit(rng), 3 * unit(rng));
    p.half = Eigen::Vector3d(size(rng), size(rng), size(rng));
    if (p.shape != Shape::kBox) p.half.y() = p.half.x();
    p.set_yaw(M_PI * unit(rng));
    const Eigen::Vector3d o(40 * unit(rng), 40 * unit(rng), 5 * unit(rng));
    const Eigen::Vector3d d = p.centre + 8 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) - o;
    double t = 0.0, t_from = 0.0;
    Eigen::Vector3d n(0, 0, 0), n_from(0, 0, 0);
    const bool hit = satloc::sim::intersect(p, o, d, 1e-3, 1e9, &t, &n);
    // The renderer's form, from the origin in the solid's frame: the same bits.
    ASSERT_EQ(satloc::sim::intersect_from(p, satloc::sim::local_point(p, o), d, 1e-3, 1e9, &t_from, &n_from), hit);
    if (!hit) continue;
    ASSERT_EQ(t_from, t);
    ASSERT_EQ(n_from, n);
    ++hits;
    ASSERT_LE(((o + t * d) - p.centre).norm(), satloc::sim::bounding_radius(p) * (1.0 + 1e-9)) << i;
  }
  EXPECT_GT(hits, 10000);  // (18572)
}
