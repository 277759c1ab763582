// Known-answer tests of the thinning of frame clouds before the merge and the overlay
// (mapping/thinning.h) and of the weighted merge it feeds.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "satloc/mapping/cloud_map.h"
#include "satloc/mapping/overlay.h"
#include "satloc/mapping/thinning.h"

namespace {

using satloc::mapping::atRunStarts;
using satloc::mapping::CloudMap;
using satloc::mapping::CloudMapParams;
using satloc::mapping::MappingError;
using satloc::mapping::thinCloud;
using satloc::stereo::PointCloud;

const Eigen::Isometry3d kIdentity = Eigen::Isometry3d::Identity();

TEST(Thinning, NeighboursWithinTheSpacingOfTheRunsFirstBecomeTheirMean) {
  // A row of pixels 1 cm apart, then a depth jump: runs of 0-2 cm and 3-5 cm (3 cm from the
  // first is beyond 2.5 cm), and the far point alone.
  PointCloud c;
  for (int i = 0; i < 6; ++i) c.xyz.emplace_back(0.01f * i, 0.5f, 4.0f);
  c.xyz.emplace_back(0.06f, 0.5f, 9.0f);
  for (int i = 0; i < 7; ++i) c.rgb.emplace_back(10 * i, 100, 200 - i);
  const auto t = thinCloud(c, 0.025);
  ASSERT_EQ(t.cloud.size(), 3u);
  EXPECT_EQ(t.input_points, 7u);
  EXPECT_EQ(t.weight, (std::vector<uint32_t>{3, 3, 1}));
  EXPECT_EQ(t.first, (std::vector<uint32_t>{0, 3, 6}));
  EXPECT_NEAR(t.cloud.xyz[0].x, 0.01, 1e-6);
  EXPECT_NEAR(t.cloud.xyz[1].x, 0.04, 1e-6);
  EXPECT_NEAR(t.cloud.xyz[1].z, 4.0, 1e-6);
  EXPECT_NEAR(t.cloud.xyz[2].z, 9.0, 1e-6);
  EXPECT_EQ(t.cloud.rgb[0], cv::Vec3b(10, 100, 199));   // mean of (0, 10, 20), (200, 199, 198)
  EXPECT_EQ(t.cloud.rgb[1], cv::Vec3b(40, 100, 196));
  const std::vector<uint8_t> labels = {0, 0, 0, 2, 2, 2, 1};
  EXPECT_EQ(atRunStarts(t, labels), (std::vector<uint8_t>{0, 2, 1}));
}

TEST(Thinning, SpacingZeroKeepsEveryPointAndBadPointsPassAlone) {
  PointCloud c;
  c.xyz = {{0.f, 0.f, 1.f}, {0.f, 0.f, 1.f}, {std::numeric_limits<float>::quiet_NaN(), 0.f, 1.f}, {0.f, 0.f, 1.f}};
  EXPECT_EQ(thinCloud(c, 0.0).cloud.size(), 4u);  // even identical neighbours
  const auto t = thinCloud(c, 0.025);
  EXPECT_EQ(t.weight, (std::vector<uint32_t>{2, 1, 1}));
  EXPECT_TRUE(std::isnan(t.cloud.xyz[1].x));
  EXPECT_TRUE(t.cloud.rgb.empty());  // no colours in, none out
  CloudMap map;
  const auto counts = map.insert(t.cloud, kIdentity, &t.weight);
  EXPECT_EQ(counts.invalid, 1u);
  EXPECT_EQ(counts.created + counts.merged, 3u);
  EXPECT_EQ(map.stats().points_in, 4u);
  EXPECT_EQ(map.cell(0.0, 0.0).at(0).count, 3u);
  EXPECT_THROW(thinCloud(c, -0.01), MappingError);
  EXPECT_THROW(thinCloud(c, std::numeric_limits<double>::infinity()), MappingError);
  c.rgb.resize(2);
  EXPECT_THROW(thinCloud(c, 0.025), MappingError);
}

TEST(Thinning, AThinnedCloudMergesAsItsPoints) {
  // A 5 x 5 cm patch of ground at 3 mm pixels, z 0 and 2 mm, in one cell: the merged cluster
  // has the same count and mean z whether the cloud is thinned or not.
  PointCloud c;
  for (int r = 0; r < 16; ++r)
    for (int k = 0; k < 16; ++k) {
      c.xyz.emplace_back(0.0015f + 0.003f * k, 0.0015f + 0.003f * r, (k % 2) * 0.002f);
      c.rgb.emplace_back(r * 10, k * 10, 50);
    }
  CloudMap all, thinned;
  all.insert(c, kIdentity);
  const auto t = thinCloud(c, 0.025);
  EXPECT_LT(t.cloud.size(), 64u);  // 16 points a row in runs of at most 9
  thinned.insert(t.cloud, kIdentity, &t.weight);
  const auto a = all.cell(0.02, 0.02), b = thinned.cell(0.02, 0.02);
  ASSERT_EQ(a.size(), 1u);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(a[0].count, 256u);
  EXPECT_EQ(b[0].count, 256u);
  EXPECT_NEAR(b[0].xyz.z(), 0.001, 1e-6);
  EXPECT_NEAR(a[0].xyz.x(), 0.024, 1e-3);  // each merge step rounds to 1/256 of the cell
  EXPECT_NEAR(b[0].xyz.x(), 0.024, 1e-3);
  EXPECT_NEAR(b[0].xyz.y(), 0.024, 1e-3);
  EXPECT_NEAR(b[0].rgb[0], a[0].rgb[0], 1);
  // The weights must match the points.
  std::vector<uint32_t> short_weights(t.cloud.size() - 1, 1);
  EXPECT_THROW(thinned.insert(t.cloud, kIdentity, &short_weights), MappingError);
  CloudMapParams p;
  p.point_spacing_m = 0.06;  // beyond the 5 cm cell
  EXPECT_THROW(CloudMap{p}, MappingError);
}

}  // namespace
