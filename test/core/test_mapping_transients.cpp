// Known-answer tests of the floating-transients export filter
// (CloudMapParams::drop_floating_transients): a 1 m square of road (z = 0, one point a 5 cm
// cell) seen in 3 frames, with a 20 cm hole that no frame saw, over which one frame saw a
// car's side 1 m up. The map's origin is the camera's, so every point is within 2 m of it.
#include <gtest/gtest.h>

#include <vector>

#include "satloc/mapping/cloud_map.h"
#include "test_mapping_util.h"

namespace {

using satloc::mapping::CloudMap;
using satloc::mapping::CloudMapParams;
using satloc::mapping::MapPoint;
using satloc::mapping::MappingError;

using satloc::mapping::test::cloudOf;
using satloc::mapping::test::kIdentity;

constexpr double kCell = 0.05;

bool inHole(int i, int j, int hole_i, int hole_j) { return i >= hole_i && i < hole_i + 4 && j >= hole_j && j < hole_j + 4; }

// One point at the middle of each cell (i, j) of the 20 x 20 square from (x0, y0), the 4 x 4
// hole at cell (hole_i, hole_j) left out, at z; or only the hole's cells.
satloc::stereo::PointCloud square(double x0, double y0, int hole_i, int hole_j, double z, bool hole_only) {
  std::vector<cv::Point3f> xyz;
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j)
      if (inHole(i, j, hole_i, hole_j) == hole_only)
        xyz.emplace_back(static_cast<float>(x0 + (i + 0.5) * kCell), static_cast<float>(y0 + (j + 0.5) * kCell),
                         static_cast<float>(z));
  return cloudOf(xyz);
}

struct Scene {
  double x0 = 0.0, y0 = 0.0;
  int hole_i = 8, hole_j = 8;
  int road_frames = 3, car_frames = 1;
  double car_z = 1.0;
  Eigen::Isometry3d car_pose = kIdentity;  // map <- the car's cloud (the cloud is moved back by its translation)
};

// Clusters exported over the hole.
size_t holeClusters(const CloudMapParams& p, const Scene& s, size_t* transient_cells = nullptr) {
  CloudMap map(p);
  for (int f = 0; f < s.road_frames; ++f) map.insert(square(s.x0, s.y0, s.hole_i, s.hole_j, 0.0, false), kIdentity);
  satloc::stereo::PointCloud car = square(s.x0, s.y0, s.hole_i, s.hole_j, s.car_z, true);
  const Eigen::Vector3d t = s.car_pose.translation();
  for (cv::Point3f& q : car.xyz) q -= cv::Point3f(static_cast<float>(t.x()), static_cast<float>(t.y()), static_cast<float>(t.z()));
  for (int f = 0; f < s.car_frames; ++f) map.insert(car, s.car_pose);
  size_t n = 0;
  const double hx = s.x0 + s.hole_i * kCell, hy = s.y0 + s.hole_j * kCell;
  map.forEach([&](const MapPoint& m) {
    n += m.xyz.x() >= hx && m.xyz.x() < hx + 4 * kCell && m.xyz.y() >= hy && m.xyz.y() < hy + 4 * kCell;
  });
  if (transient_cells != nullptr) *transient_cells = map.exportStats().transient_cells;
  return n;
}

TEST(CloudMapTransients, ACarOverUnseenRoadIsLeftOut) {
  CloudMapParams p;
  size_t cells = 0;
  EXPECT_EQ(holeClusters(p, Scene(), &cells), 0u);
  EXPECT_EQ(cells, 16u);
  p.drop_floating_transients = false;
  EXPECT_EQ(holeClusters(p, Scene(), &cells), 16u);
  EXPECT_EQ(cells, 0u);
}

TEST(CloudMapTransients, StaticStructureStays) {
  Scene seen_often;
  seen_often.car_frames = 3;  // min_cluster_frames
  EXPECT_EQ(holeClusters(CloudMapParams(), seen_often), 16u);
  Scene low;
  low.car_z = 0.4;  // below transient_height_m
  EXPECT_EQ(holeClusters(CloudMapParams(), low), 16u);
}

TEST(CloudMapTransients, GroundSeenInFewFramesIsNoEvidence) {
  Scene s;
  s.road_frames = 2;
  EXPECT_EQ(holeClusters(CloudMapParams(), s), 16u);
}

TEST(CloudMapTransients, FarClustersAreNotJudged) {
  Scene s;
  s.car_pose.translation() = Eigen::Vector3d(0.0, 0.0, -20.0);  // the car's points 20 m from their camera
  EXPECT_EQ(holeClusters(CloudMapParams(), s), 16u);
}

TEST(CloudMapTransients, TheGroundIsFoundAcrossTileBorders) {
  // The hole is the corner cells of the square, and the only cells of tile (1, 1) (from
  // 1.6 m): all the road is in three other tiles.
  Scene s;
  s.x0 = s.y0 = 1.6 - 16 * kCell;
  s.hole_i = s.hole_j = 16;
  EXPECT_EQ(holeClusters(CloudMapParams(), s), 0u);
  // Out of reach: with a radius of 0 only the hole's own block (4 x 4 cells) is looked at.
  CloudMapParams p;
  p.transient_radius_m = 0.0;
  EXPECT_EQ(holeClusters(p, s), 16u);
}

TEST(CloudMapTransients, BadParametersAreRefused) {
  CloudMapParams p;
  p.transient_radius_m = 1.7;  // beyond 32 cells of 5 cm
  EXPECT_THROW(CloudMap{p}, MappingError);
  p = CloudMapParams();
  p.transient_height_m = -0.1;
  EXPECT_THROW(CloudMap{p}, MappingError);
}

}  // namespace
