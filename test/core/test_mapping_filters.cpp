// Known-answer tests of the mapping module's support and its filters: the range-weighted
// means, the max merge range, and the export filters by frames and of passed objects.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "satloc/mapping/cloud_map.h"
#include "test_mapping_util.h"

namespace {

using satloc::mapping::CloudMap;
using satloc::mapping::CloudMapParams;
using satloc::mapping::MapPoint;
using satloc::mapping::MappingError;
using satloc::stereo::PointCloud;

using satloc::mapping::test::cloudOf;
using satloc::mapping::test::kIdentity;

// A camera at `t` (no rotation) seeing the point `forward` m ahead along its z: the point
// is at map t + (0, 0, forward), at range `forward` from the cloud's origin.
Eigen::Isometry3d cameraAt(double x, double y, double z) {
  Eigen::Isometry3d T = kIdentity;
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

TEST(CloudMap, RangeWeightsMakeTheMeanFollowTheNearPoints) {
  // One cell: z = 0.00 seen from 5 m, z = 0.08 from 20 m (within the 10 cm tolerance).
  auto meanZ = [](double power) {
    CloudMapParams p;
    p.range_weight_power = power;
    p.merge_range_m = 0.0;  // (at 15 m the 20 m point would only open an empty cell)
    CloudMap map(p);
    map.insert(cloudOf({{0.0f, 0.0f, 5.0f}}), cameraAt(0.02, 0.02, -5.0));
    map.insert(cloudOf({{0.0f, 0.0f, 20.0f}}), cameraAt(0.02, 0.02, -19.92));
    const auto cell = map.cell(0.02, 0.02);
    EXPECT_EQ(cell.size(), 1u);
    EXPECT_EQ(cell.at(0).count, 2u);
    EXPECT_EQ(cell.at(0).frames, 2u);
    EXPECT_FLOAT_EQ(cell.at(0).min_range_m, 5.0f);
    return cell.at(0).xyz.z();
  };
  EXPECT_NEAR(meanZ(0.0), 0.04, 1e-5);                                           // plain mean
  EXPECT_NEAR(meanZ(2.0), 0.08 * (1.0 / 400) / (1.0 / 25 + 1.0 / 400), 1e-5);   // 0.0047
  EXPECT_NEAR(meanZ(4.0), 0.08 * (1.0 / 160000) / (1.0 / 625 + 1.0 / 160000), 1e-5);
  CloudMapParams p;
  p.range_weight_power = -1.0;
  EXPECT_THROW(CloudMap{p}, MappingError);
}

TEST(CloudMap, BeyondTheMergeRangePointsOnlyFillEmptyCells) {
  CloudMapParams p;
  p.merge_range_m = 10.0;
  p.min_cluster_points = 1;
  CloudMap map(p);
  // Cell A at (0.02, 0.02): first seen from 20 m at z = 0.30 (a far outlier), which opens it.
  map.insert(cloudOf({{0.0f, 0.0f, 20.0f}}), cameraAt(0.02, 0.02, -19.7));
  // From 20 m again at z = 0.0: the cell is occupied, so the far point is dropped.
  auto counts = map.insert(cloudOf({{0.0f, 0.0f, 20.0f}}), cameraAt(0.02, 0.02, -20.0));
  EXPECT_EQ(counts.far_dropped, 1u);
  EXPECT_EQ(counts.created + counts.merged, 0u);
  // From 5 m at z = 0.0 twice: a near cluster beside the far one.
  map.insert(cloudOf({{0.0f, 0.0f, 5.0f}}), cameraAt(0.02, 0.02, -5.0));
  map.insert(cloudOf({{0.0f, 0.0f, 5.0f}}), cameraAt(0.02, 0.02, -5.0));
  // Cell B at (1.02, 0.02): seen from 30 m only; it stays, as the only view of its cell.
  map.insert(cloudOf({{0.0f, 0.0f, 30.0f}}), cameraAt(1.02, 0.02, -30.0));
  EXPECT_EQ(map.stats().far_dropped, 1u);
  EXPECT_EQ(map.stats().clusters, 3u);
  EXPECT_EQ(map.cell(0.02, 0.02).size(), 2u);  // the map keeps both
  const auto points = map.points();
  ASSERT_EQ(points.size(), 2u);  // the export leaves the far outlier out
  for (const MapPoint& m : points) EXPECT_NEAR(m.xyz.z(), 0.0, 1e-5);
  const auto e = map.exportStats();
  EXPECT_EQ(e.cells, 2u);
  EXPECT_EQ(e.far_clusters, 1u);
  EXPECT_EQ(e.outlier_clusters, 1u);
  EXPECT_EQ(e.outlier_points, 1u);
  p.merge_range_m = -1.0;
  EXPECT_THROW(CloudMap{p}, MappingError);
}

TEST(CloudMap, MinClusterFramesDropsWhatFewFramesSawBesideABetterSeenCluster) {
  CloudMapParams p;
  p.min_cluster_frames = 3;
  p.drop_floating_transients = false;  // (it would take cell A's car first: test_mapping_transients)
  CloudMap map(p);
  // Cell A: the road (z = 0) in 3 frames, one point each; a passing car's rear (z = 1.0)
  // in one frame, with 5 points: heavier, but seen once.
  for (int f = 0; f < 3; ++f) map.insert(cloudOf({{0.01f, 0.01f, 0.0f}}), kIdentity);
  map.insert(cloudOf({{0.01f, 0.01f, 1.0f}, {0.02f, 0.01f, 1.0f}, {0.03f, 0.01f, 1.0f}, {0.01f, 0.02f, 1.0f},
                      {0.02f, 0.02f, 1.0f}}),
             kIdentity);
  // Cell B: 4 points in one frame: one frame, however many points.
  map.insert(cloudOf({{5.01f, 5.01f, 0.0f}, {5.02f, 5.01f, 0.0f}, {5.03f, 5.01f, 0.0f}, {5.01f, 5.02f, 0.0f}}),
             kIdentity);
  // Cell C: the road in 2 frames (under 3, but more than the car's 1) and a car in 1; cell D:
  // two surfaces in 2 frames each, both kept.
  for (int f = 0; f < 2; ++f) map.insert(cloudOf({{2.01f, 0.01f, 0.0f}, {3.01f, 0.01f, 0.0f}, {3.01f, 0.01f, 2.0f}}), kIdentity);
  map.insert(cloudOf({{2.01f, 0.01f, 1.0f}, {2.02f, 0.01f, 1.0f}, {2.03f, 0.01f, 1.0f}}), kIdentity);
  EXPECT_EQ(map.cell(2.01, 0.01).size(), 2u);
  const auto a = map.cell(0.01, 0.01);
  ASSERT_EQ(a.size(), 2u);
  EXPECT_EQ(a[0].frames, 3u);
  EXPECT_EQ(a[1].frames, 1u);
  EXPECT_EQ(a[1].count, 5u);
  ASSERT_EQ(map.cell(5.01, 5.01).size(), 1u);
  EXPECT_EQ(map.cell(5.01, 5.01)[0].frames, 1u);
  const auto points = map.points();
  ASSERT_EQ(points.size(), 5u);  // the road of A and C, B (its cell's only cluster), both of D
  EXPECT_EQ(std::count_if(points.begin(), points.end(), [](const MapPoint& m) { return std::abs(m.xyz.z()) < 1e-5; }), 4);
  EXPECT_EQ(std::count_if(points.begin(), points.end(), [](const MapPoint& m) { return std::abs(m.xyz.z() - 2.0f) < 1e-5; }),
            1);
  const auto e = map.exportStats();
  EXPECT_EQ(e.few_frames_clusters, 2u);
  EXPECT_EQ(e.outlier_points, 8u);
  EXPECT_EQ(e.cells, 4u);
  p.min_cluster_frames = 0;
  EXPECT_THROW(CloudMap{p}, MappingError);
}

TEST(CloudMap, APassedObjectIsLeftOutButStaticStructureStays) {
  auto build = [](bool drop_passed) {
    CloudMapParams p;
    p.min_cluster_points = 1;
    p.drop_passed_objects = drop_passed;
    auto map = std::make_unique<CloudMap>(p);  // min_cluster_frames 3
    // Frames 1 and 2: cell A holds a car's rear at z = 1.0 over the road, which they cannot
    // see. Frames 3 and 4: the car drove on; A's road is seen, no longer the car (as many
    // frames as the car: min_cluster_frames alone keeps both). Cell B: a sign at z = 3.0
    // over the road, both seen in all 4 frames. Cell C: a floor that frame 3 alone saw and
    // a ledge 0.5 m above it that frame 4 alone saw: nothing saw the floor after the ledge.
    for (int f = 1; f <= 4; ++f) {
      std::vector<cv::Point3f> xyz = {{2.01f, 0.01f, 3.0f}, {2.01f, 0.01f, 0.0f}};
      xyz.emplace_back(0.01f, 0.01f, f <= 2 ? 1.0f : 0.0f);
      if (f >= 3) xyz.emplace_back(4.01f, 0.01f, f == 3 ? 0.0f : 0.5f);
      map->insert(cloudOf(xyz), kIdentity);
    }
    return map;
  };
  auto zs = [](const CloudMap& map, double x) {
    std::vector<float> z;
    for (const MapPoint& m : map.points())
      if (std::abs(m.xyz.x() - x) < 0.05) z.push_back(m.xyz.z());
    std::sort(z.begin(), z.end());
    return z;
  };
  const auto map = build(true);
  EXPECT_EQ(zs(*map, 0.025), std::vector<float>({0.0f}));        // the car is left out
  EXPECT_EQ(zs(*map, 2.025), std::vector<float>({0.0f, 3.0f}));  // the sign stays
  EXPECT_EQ(zs(*map, 4.025), std::vector<float>({0.0f, 0.5f}));  // both stay
  EXPECT_EQ(map->exportStats().passed_clusters, 1u);
  EXPECT_EQ(map->exportStats().few_frames_clusters, 0u);
  const auto keep = build(false);
  EXPECT_EQ(zs(*keep, 0.025), std::vector<float>({0.0f, 1.0f}));
  EXPECT_EQ(keep->exportStats().passed_clusters, 0u);
}

TEST(CloudMap, LabelsAreRecordedPerClusterAndCheckedForSize) {
  CloudMap map;
  const std::vector<uint8_t> labels = {2, 0, 9};
  map.insert(cloudOf({{0.01f, 0.01f, 0.0f}, {0.02f, 0.01f, 0.0f}, {5.01f, 5.01f, 0.0f}}), kIdentity, nullptr, &labels);
  EXPECT_EQ(map.cell(0.01, 0.01).at(0).labels, 0x05);  // labels 0 and 2
  EXPECT_EQ(map.cell(5.01, 5.01).at(0).labels, 0x80);  // 9 recorded as 7
  const std::vector<uint8_t> short_labels = {1};
  EXPECT_THROW(map.insert(cloudOf({{0.0f, 0.0f, 0.0f}, {1.0f, 0.0f, 0.0f}}), kIdentity, nullptr, &short_labels),
               MappingError);
}

}  // namespace
