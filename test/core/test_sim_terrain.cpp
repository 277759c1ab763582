// Known-answer tests of the rays against the simulator's terrain (satloc/sim/terrain_rays.h):
// the hits of a row, mostly interpolated between exact ones, lie on the surface.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "satloc/sim/terrain_rays.h"

using namespace satloc::sim;

namespace {

/// The rays of image row v of a 1024 x 768 BumbleBee2 camera 1.7 m above the terrain at
/// (x, y), looking along `yaw` with a little pitch and roll (suspension noise).
std::vector<Eigen::Vector3d> row_rays(int v, double yaw, double pitch, double roll) {
  Eigen::Matrix3d base_R_optical;
  base_R_optical << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX())).toRotationMatrix() *
                            base_R_optical;
  std::vector<Eigen::Vector3d> d(1024);
  for (int u = 0; u < 1024; ++u) d[u] = R * Eigen::Vector3d((u - 511.5) / 817.0, (v - 383.5) / 817.0, 1.0);
  return d;
}

/// The first point where the ray goes under the surface, nearer than t_max, by marching
/// in steps of 1 cm of height or 0.2 % of the distance and bisecting (-1 if none): the
/// answer that Newton's method from a guess may miss behind a crest.
double first_hit(const Terrain& terrain, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max) {
  auto f = [&](double t) { const Eigen::Vector3d p = o + t * d; return p.z() - terrain.height(p.x(), p.y()); };
  double t0 = 0.0, f0 = f(0.0);
  while (t0 < t_max) {
    const double t1 = std::min(t_max, t0 + std::max(0.01 / d.norm(), 0.002 * t0));
    const double f1 = f(t1);
    if (f0 > 0.0 && f1 <= 0.0) {
      double lo = t0, hi = t1;
      for (int i = 0; i < 60; ++i) (f(0.5 * (lo + hi)) > 0.0 ? lo : hi) = 0.5 * (lo + hi);
      return 0.5 * (lo + hi);
    }
    t0 = t1, f0 = f1;
  }
  return -1.0;
}

}  // namespace

TEST(SimTerrainRays, RowHitsLieOnTheSurfaceAsNewtonsDo) {
  // The presets' hills (4 m, 500 m) and steeper ones (6 m, 150 m) whose crests hide
  // ground near the horizon, seen from several places, headings and rows.
  long hits = 0, differ = 0, row_first = 0, ref_first = 0;
  for (const Terrain& terrain : {Terrain(4.0, 500.0, 7), Terrain(6.0, 150.0, 4)}) {
    for (int place = 0; place < 6; ++place) {
      const double x = -800.0 + 310.0 * place, y = 120.0 * place - 300.0;
      const Eigen::Vector3d o(x, y, terrain.height(x, y) + 1.7);
      for (int v = 380; v < 768; v += 7) {
        const std::vector<Eigen::Vector3d> d = row_rays(v, 0.9 * place, 0.01 * (place - 2), 0.012 * (3 - place));
        std::vector<TerrainHit> row(d.size());
        terrain_hits_along(terrain, o, static_cast<int>(d.size()), d.data(), 800.0, row.data());
        // The reference: Newton's method for each ray, from the previous ray's hit (the
        // renderer before the interpolation).
        double guess = -1.0;
        for (size_t u = 0; u < d.size(); ++u) {
          const TerrainHit ref = terrain_hit(terrain, o, d[u], 800.0, guess);
          guess = ref.hit ? ref.t : -1.0;
          if (row[u].hit) {
            ++hits;
            const Eigen::Vector3d p = o + row[u].t * d[u];
            Eigen::Vector2d g;
            const double z = terrain.height_gradient(p.x(), p.y(), &g);
            ASSERT_LT(std::abs(p.z() - z), 2e-6) << "row " << v << " pixel " << u << " place " << place;
            // The normal within 1e-5 rad: its shading within 1e-5 of itself (1 DN is 4e-3).
            ASSERT_LT((row[u].g - g).norm(), 1e-5) << "row " << v << " pixel " << u << " place " << place;
          }
          // Within Newton's tolerance (1e-6 m) of the surface, along the ray that is 1e-6 m
          // over the rate at which the ray sinks under it; else another root (behind a
          // crest) or a miss: which of the two found the first hit?
          const Eigen::Vector2d g = terrain.gradient(o.x() + row[u].t * d[u].x(), o.y() + row[u].t * d[u].y());
          const double sink = std::abs(d[u].z() - g.dot(d[u].head<2>()));
          if (ref.hit == row[u].hit && (!ref.hit || std::abs(row[u].t - ref.t) * sink < 3e-6)) continue;
          ++differ;
          const double first = first_hit(terrain, o, d[u], 800.0);
          auto is_first = [&](const TerrainHit& h) {
            return first < 0.0 ? !h.hit : h.hit && std::abs(h.t - first) < 1e-3 * first;
          };
          row_first += is_first(row[u]);
          ref_first += is_first(ref);
        }
      }
    }
  }
  std::printf("[ sim      ] %ld hits, %ld differ from Newton ray by ray: first hit %ld of them, Newton %ld\n", hits,
              differ, row_first, ref_first);
  EXPECT_GT(hits, 300000);
  // Rays that the two find differently: a few at a grazing horizon, and there the
  // interpolated rows find the first hit at least as often.
  EXPECT_LT(differ, hits / 1000);
  EXPECT_GE(row_first, ref_first);
}

TEST(SimTerrainRays, FlatGroundHitsArePlaneHits) {
  const Terrain flat;
  const Eigen::Vector3d o(3.0, -2.0, 1.7);
  const std::vector<Eigen::Vector3d> d = row_rays(500, 0.4, 0.0, 0.02);
  std::vector<TerrainHit> row(d.size());
  terrain_hits_along(flat, o, static_cast<int>(d.size()), d.data(), 800.0, row.data());
  for (size_t u = 0; u < d.size(); ++u) {
    ASSERT_TRUE(row[u].hit);
    EXPECT_DOUBLE_EQ(row[u].t, -1.7 / d[u].z());
    EXPECT_EQ(row[u].g, Eigen::Vector2d::Zero());
  }
}
