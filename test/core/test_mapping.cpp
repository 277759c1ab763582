// Known-answer tests of the mapping module: the z-clustered x-y grid merge, its PLY / PCD
// files, the lowest-z overlay and the TUM trajectory.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <tuple>

#include "satloc/mapping/cloud_io.h"
#include "satloc/mapping/cloud_map.h"
#include "test_mapping_util.h"
#include "satloc/mapping/overlay.h"
#include "satloc/mapping/trajectory.h"

namespace {

namespace fs = std::filesystem;
using satloc::mapping::CloudMap;
using satloc::mapping::CloudMapParams;
using satloc::mapping::MapPoint;
using satloc::mapping::MappingError;
using satloc::mapping::OverlayCanvas;
using satloc::mapping::OverlayParams;
using satloc::stereo::PointCloud;

using satloc::mapping::test::cloudOf;
using satloc::mapping::test::kIdentity;

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("satloc_mapping_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                                        "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST(CloudMap, TrunkUnderCanopyStaysTwoClusters) {
  CloudMapParams p;  // 5 cm cells, 10 cm z tolerance
  p.range_weight_power = 0.0;  // plain means (the points are 0.5 to 4 m from the origin)
  CloudMap map(p);
  // One cell (x, y in [1.00, 1.05)): a trunk at z = 0.5 and a canopy at z = 4.0.
  map.insert(cloudOf({{1.01f, 1.01f, 0.50f}, {1.02f, 1.03f, 0.52f}}, {100, 0, 0}), kIdentity);
  map.insert(cloudOf({{1.04f, 1.02f, 4.00f}, {1.03f, 1.01f, 4.04f}}, {0, 200, 0}), kIdentity);
  const auto cell = map.cell(1.02, 1.02);
  ASSERT_EQ(cell.size(), 2u);
  EXPECT_NEAR(cell[0].xyz.z(), 0.51, 1e-5);
  EXPECT_EQ(cell[0].count, 2u);
  EXPECT_EQ(cell[0].rgb, cv::Vec3b(100, 0, 0));
  EXPECT_NEAR(cell[1].xyz.z(), 4.02, 1e-5);
  EXPECT_EQ(cell[1].rgb, cv::Vec3b(0, 200, 0));
  EXPECT_EQ(map.stats().cells, 1u);
  EXPECT_EQ(map.stats().clusters, 2u);
}

TEST(CloudMap, ClosePointsMergeToTheirMean) {
  CloudMapParams p;
  p.range_weight_power = 0.0;  // plain means (RangeWeightsMakeTheMeanFollowTheNearPoints weighs them)
  CloudMap map(p);
  PointCloud c = cloudOf({{0.01f, 0.01f, 1.00f}, {0.02f, 0.03f, 1.04f}, {0.04f, 0.02f, 1.09f}});
  c.rgb[0] = cv::Vec3b(0, 0, 0);
  c.rgb[1] = cv::Vec3b(30, 60, 90);
  c.rgb[2] = cv::Vec3b(60, 120, 180);
  const auto counts = map.insert(c, kIdentity);
  EXPECT_EQ(counts.created, 1u);
  EXPECT_EQ(counts.merged, 2u);
  const auto cell = map.cell(0.0, 0.0);
  ASSERT_EQ(cell.size(), 1u);
  // Positions are kept to 1/256 of the cell (0.2 mm).
  EXPECT_NEAR(cell[0].xyz.x(), 0.07f / 3, 2e-4);
  EXPECT_NEAR(cell[0].xyz.y(), 0.02, 2e-4);
  EXPECT_NEAR(cell[0].xyz.z(), 1.0433333, 1e-5);
  EXPECT_EQ(cell[0].rgb, cv::Vec3b(30, 60, 90));
  EXPECT_EQ(cell[0].count, 3u);
  // Neighbouring cells (also across zero, where floor matters) stay apart.
  map.insert(cloudOf({{-0.01f, 0.01f, 1.0f}, {0.06f, 0.01f, 1.0f}}), kIdentity);
  EXPECT_EQ(map.stats().cells, 3u);
}

TEST(CloudMap, PlacesCloudsByThePose) {
  CloudMap map;
  Eigen::Isometry3d map_T_cloud = Eigen::Isometry3d::Identity();
  map_T_cloud.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  map_T_cloud.translation() = Eigen::Vector3d(10.0, 20.0, 0.5);
  map.insert(cloudOf({{1.0f, 0.0f, 0.0f}}), map_T_cloud);  // forward 1 m, rotated to +y
  const auto points = map.points();
  ASSERT_EQ(points.size(), 1u);
  EXPECT_NEAR(points[0].xyz.x(), 10.0, 2e-4);  // to 1/256 of the cell
  EXPECT_NEAR(points[0].xyz.y(), 21.0, 2e-4);
  EXPECT_NEAR(points[0].xyz.z(), 0.5, 1e-5);
}

TEST(CloudMap, BadPointsAndEmptyCloudsAreSkippedWithCounts) {
  CloudMap map;
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  const auto counts = map.insert(cloudOf({{nan, 0, 0}, {0, inf, 0}, {1e8f, 0, 0}, {0.5f, 0.5f, 0.0f}}), kIdentity);
  EXPECT_EQ(counts.invalid, 3u);
  EXPECT_EQ(counts.created, 1u);
  map.insert(PointCloud(), kIdentity);
  EXPECT_EQ(map.stats().frames, 2u);
  EXPECT_EQ(map.stats().empty_frames, 1u);
  EXPECT_EQ(map.stats().invalid, 3u);
  EXPECT_EQ(map.stats().points_in, 4u);
  Eigen::Isometry3d bad = kIdentity;
  bad.translation().x() = std::nan("");
  EXPECT_THROW(map.insert(cloudOf({{0, 0, 0}}), bad), MappingError);
  PointCloud mismatched = cloudOf({{0, 0, 0}});
  mismatched.rgb.push_back(cv::Vec3b(0, 0, 0));
  EXPECT_THROW(map.insert(mismatched, kIdentity), MappingError);
}

TEST(CloudMap, MemoryIsBoundedByMaxClusters) {
  CloudMapParams p;
  p.max_clusters = 2;
  CloudMap map(p);
  const auto counts = map.insert(cloudOf({{0, 0, 0}, {0, 0, 5}, {3, 3, 0}, {0.01f, 0.01f, 0.02f}}), kIdentity);
  EXPECT_EQ(counts.created, 2u);
  EXPECT_EQ(counts.dropped, 1u);  // a third cluster would exceed the bound
  EXPECT_EQ(counts.merged, 1u);   // merging into an existing one still works
  EXPECT_EQ(map.stats().clusters, 2u);
}

TEST(CloudMap, BadParametersAreNamed) {
  CloudMapParams p;
  p.cell_size = 0.0;
  try {
    CloudMap map(p);
    FAIL();
  } catch (const MappingError& e) {
    EXPECT_NE(std::string(e.what()).find("cell_size"), std::string::npos);
  }
}

TEST_F(TempDir, PlySurvivesAWriteAndReadRoundTrip) {
  CloudMapParams keep_all;
  keep_all.min_cluster_points = 1;  // the single-point cluster at z 4 beside the pair is kept,
  keep_all.min_cluster_frames = 1;  // though one frame saw it and two the pair
  CloudMap map(keep_all);
  map.insert(cloudOf({{1.01f, 1.01f, 0.5f}, {1.02f, 1.01f, 4.0f}, {-7.3f, 2.2f, -1.0f}}, {1, 2, 3}), kIdentity);
  map.insert(cloudOf({{1.01f, 1.02f, 0.52f}}, {201, 202, 203}), kIdentity);
  const auto written = map.points();
  const std::string path = (dir_ / "cloud.ply").string();
  const size_t bytes = satloc::mapping::writePly(path, map);
  EXPECT_EQ(bytes, fs::file_size(path));
  const auto read = satloc::mapping::readPly(path);
  ASSERT_EQ(read.size(), 3u);
  ASSERT_EQ(read.size(), written.size());
  for (size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(read[i].xyz, written[i].xyz);  // bit-exact floats
    EXPECT_EQ(read[i].rgb, written[i].rgb);
    EXPECT_EQ(read[i].count, written[i].count);
  }
  EXPECT_EQ(std::count_if(read.begin(), read.end(), [](const MapPoint& p) { return p.count == 2; }), 1);
  // No temporary file left behind.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
}

TEST_F(TempDir, PcdHasItsHeaderAndOneRecordPerCluster) {
  CloudMap map;
  map.insert(cloudOf({{0, 0, 0}, {1, 1, 1}}, {255, 0, 1}), kIdentity);
  const std::string path = (dir_ / "cloud.pcd").string();
  const size_t bytes = satloc::mapping::writePcd(path, map);
  std::ifstream in(path, std::ios::binary);
  std::string line, header;
  while (std::getline(in, line)) {
    header += line + "\n";
    if (line.rfind("DATA", 0) == 0) break;
  }
  EXPECT_NE(header.find("FIELDS x y z rgb count"), std::string::npos);
  EXPECT_NE(header.find("POINTS 2"), std::string::npos);
  EXPECT_EQ(bytes, header.size() + 2 * 20);
  float xyz[3];
  uint32_t rgb = 0;
  in.read(reinterpret_cast<char*>(xyz), 12);
  in.read(reinterpret_cast<char*>(&rgb), 4);
  EXPECT_EQ(rgb, 0xff0001u);
}

TEST_F(TempDir, BadPlyFilesAreNamed) {
  const std::string path = (dir_ / "bad.ply").string();
  std::ofstream(path) << "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n";
  EXPECT_THROW(satloc::mapping::readPly(path), MappingError);
  std::ofstream(path) << "ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\n"
                         "property float y\nproperty float z\nend_header\nabc";
  try {
    satloc::mapping::readPly(path);
    FAIL();
  } catch (const MappingError& e) {
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos);
  }
  EXPECT_THROW(satloc::mapping::readPly((dir_ / "missing.ply").string()), MappingError);
}

TEST(CloudMap, AFramesPointsOfACellMergeAsThePointsOneByOne) {
  // The same points in one cloud, consecutive (a run per cell merges as one weighted point)
  // or interleaved across two cells, or one cloud per point: the same clusters.
  const std::vector<cv::Point3f> a = {{0.01f, 0.01f, 1.00f}, {0.02f, 0.03f, 1.04f}, {0.04f, 0.02f, 1.02f}};
  const std::vector<cv::Point3f> b = {{0.11f, 0.01f, 2.00f}, {0.12f, 0.02f, 2.06f}};
  const cv::Vec3b k0(0, 0, 0), k1(30, 60, 90), k2(60, 120, 180), g1(10, 10, 10), g2(20, 20, 20);
  CloudMapParams p;
  p.range_weight_power = 0.0;  // plain means, so that the known answers are the points' means
  CloudMap runs(p), interleaved_map(p), single(p);
  PointCloud consecutive = cloudOf({a[0], a[1], a[2], b[0], b[1]});
  PointCloud interleaved = cloudOf({a[0], b[0], a[1], b[1], a[2]});
  consecutive.rgb = std::vector<cv::Vec3b>{k0, k1, k2, g1, g2};
  interleaved.rgb = std::vector<cv::Vec3b>{k0, g1, k1, g2, k2};
  const auto c1 = runs.insert(consecutive, kIdentity);
  const auto c2 = interleaved_map.insert(interleaved, kIdentity);
  EXPECT_EQ(c1.created, 2u);
  EXPECT_EQ(c1.merged, 3u);
  EXPECT_EQ(c2.created, 2u);
  EXPECT_EQ(c2.merged, 3u);
  for (size_t i = 0; i < interleaved.size(); ++i) single.insert(cloudOf({interleaved.xyz[i]}, interleaved.rgb[i]), kIdentity);
  EXPECT_EQ(single.stats().clusters, 2u);
  for (const CloudMap* other : {&interleaved_map, &single}) {
    for (double x : {0.02, 0.12}) {
      const auto r = runs.cell(x, 0.02), s = other->cell(x, 0.02);
      ASSERT_EQ(r.size(), 1u);
      ASSERT_EQ(s.size(), 1u);
      EXPECT_EQ(r[0].count, s[0].count);
      EXPECT_NEAR(r[0].xyz.x(), s[0].xyz.x(), 4e-4);  // one by one, each step rounds to 1/256 of the cell
      EXPECT_NEAR(r[0].xyz.y(), s[0].xyz.y(), 4e-4);
      EXPECT_NEAR(r[0].xyz.z(), s[0].xyz.z(), 1e-5);
      EXPECT_EQ(r[0].rgb, s[0].rgb);
    }
  }
  EXPECT_NEAR(runs.cell(0.02, 0.02)[0].xyz.z(), 1.02, 1e-5);
  EXPECT_EQ(runs.cell(0.02, 0.02)[0].rgb, cv::Vec3b(30, 60, 90));
  EXPECT_NEAR(runs.cell(0.12, 0.02)[0].xyz.x(), 0.115, 2e-4);
  // A run breaks where z jumps beyond the tolerance, so a canopy over a trunk in one run of
  // pixels still makes two clusters.
  CloudMap trunk;
  trunk.insert(cloudOf({{1.01f, 1.01f, 0.5f}, {1.02f, 1.02f, 0.52f}, {1.03f, 1.01f, 4.0f}, {1.01f, 1.03f, 4.02f}}),
               kIdentity);
  ASSERT_EQ(trunk.cell(1.02, 1.02).size(), 2u);
  EXPECT_EQ(trunk.cell(1.02, 1.02)[0].count, 2u);
}

TEST(CloudMap, PointsBeyondMaxRangeAreCountedNotMerged) {
  CloudMapParams p;
  p.max_range_m = 10.0;
  CloudMap map(p);
  Eigen::Isometry3d map_T_cam = kIdentity;
  map_T_cam.translation() = Eigen::Vector3d(100.0, 0.0, 1.7);  // the range is measured in the cloud's frame
  const auto counts = map.insert(cloudOf({{0.0f, 1.7f, 9.8f}, {0.0f, 1.7f, 9.85f}, {0.0f, 1.7f, 10.5f}}), map_T_cam);
  EXPECT_EQ(counts.out_of_range, 1u);  // |(0, 1.7, 10.5)| = 10.64 m; the others 9.95 and 9.99 m
  EXPECT_EQ(map.stats().out_of_range, 1u);
  EXPECT_EQ(map.stats().clusters, 1u);
  p.max_range_m = -1.0;
  EXPECT_THROW(CloudMap{p}, MappingError);
}

TEST(CloudMap, ExportFilterDropsLoneOutliersButNoCell) {
  CloudMap map;  // min_cluster_points 2
  // Cell A: the road seen 3 times and a lone stereo outlier 40 cm above it.
  map.insert(cloudOf({{0.01f, 0.01f, 0.0f}, {0.02f, 0.02f, 0.01f}, {0.03f, 0.01f, 0.0f}, {0.02f, 0.02f, 0.4f}}),
             kIdentity);
  // Cell B: a single point, far away: the cell's only cluster, so it stays.
  map.insert(cloudOf({{5.01f, 5.01f, 0.0f}}), kIdentity);
  // Cell C: two lone points (no cluster reaches 2): both stay.
  map.insert(cloudOf({{9.01f, 9.01f, 0.0f}, {9.02f, 9.02f, 1.0f}}), kIdentity);
  EXPECT_EQ(map.stats().clusters, 5u);
  const auto points = map.points();
  EXPECT_EQ(points.size(), 4u);
  EXPECT_EQ(std::count_if(points.begin(), points.end(), [](const MapPoint& m) { return m.xyz.z() > 0.3f && m.xyz.x() < 1; }),
            0);
  const auto e = map.exportStats();
  EXPECT_EQ(e.cells, 3u);
  EXPECT_EQ(e.clusters, 4u);
  EXPECT_EQ(e.outlier_clusters, 1u);
  EXPECT_EQ(e.outlier_points, 1u);
  EXPECT_EQ(e.tiles, 3u);
  EXPECT_EQ(map.cell(0.02, 0.02).size(), 2u);  // the map itself keeps it (a later frame may confirm it)
  CloudMapParams p;
  p.min_cluster_points = 0;
  EXPECT_THROW(CloudMap{p}, MappingError);
}

TEST_F(TempDir, GridFileSurvivesAWriteAndReadRoundTrip) {
  CloudMapParams keep_all;
  keep_all.min_cluster_points = 1;
  keep_all.min_cluster_frames = 1;
  CloudMap map(keep_all);
  PointCloud c = cloudOf({{1.01f, 1.01f, 0.5f}, {1.02f, 1.01f, 4.0f}, {-7.33f, 2.21f, -1.0f}, {-7.31f, 2.22f, -0.9801f}},
                         {1, 2, 3});
  c.rgb[1] = cv::Vec3b(200, 100, 50);
  map.insert(c, kIdentity);
  for (int i = 0; i < 300; ++i) map.insert(cloudOf({{1.03f, 1.04f, 0.5f}}, {1, 2, 3}), kIdentity);  // count 301
  const std::string path = (dir_ / "cloud_grid.ply").string();
  const auto stats = satloc::mapping::writeGridPly(path, map);
  EXPECT_EQ(stats.bytes, fs::file_size(path));
  EXPECT_EQ(stats.clusters, 3u);
  EXPECT_EQ(stats.tiles, 2u);  // (1, 1) and (-7.3, 2.2) lie in different 1.6 m tiles
  double cell = 0.0;
  auto read = satloc::mapping::readGridPly(path, &cell);
  EXPECT_DOUBLE_EQ(cell, 0.05);
  ASSERT_EQ(read.size(), 3u);
  std::sort(read.begin(), read.end(), [](const MapPoint& a, const MapPoint& b) { return a.xyz.z() < b.xyz.z(); });
  // Cell centres; z to the millimetre; counts saturate at 255.
  EXPECT_NEAR(read[0].xyz.x(), -7.325, 1e-5);
  EXPECT_NEAR(read[0].xyz.y(), 2.225, 1e-5);
  EXPECT_NEAR(read[0].xyz.z(), -0.99005, 5e-4);
  EXPECT_EQ(read[0].count, 2u);
  EXPECT_NEAR(read[1].xyz.x(), 1.025, 1e-5);
  EXPECT_NEAR(read[1].xyz.y(), 1.025, 1e-5);
  EXPECT_NEAR(read[1].xyz.z(), 0.5, 5e-4);
  EXPECT_EQ(read[1].count, 255u);
  EXPECT_EQ(read[1].rgb, cv::Vec3b(1, 2, 3));
  EXPECT_NEAR(read[2].xyz.z(), 4.0, 5e-4);
  EXPECT_EQ(read[2].rgb, cv::Vec3b(200, 100, 50));
  // The header plus 144 bytes a tile and 6 a cluster.
  std::ifstream in(path, std::ios::binary);
  std::string line;
  size_t header = 0;
  while (std::getline(in, line)) {
    header += line.size() + 1;
    if (line == "end_header") break;
  }
  EXPECT_EQ(stats.bytes, header + 2 * 144 + 3 * 6);
  // A float PLY is not a grid map; a truncated grid map is named.
  satloc::mapping::writePly((dir_ / "float.ply").string(), map);
  EXPECT_THROW(satloc::mapping::readGridPly((dir_ / "float.ply").string()), MappingError);
  fs::resize_file(path, stats.bytes - 4);
  try {
    satloc::mapping::readGridPly(path);
    FAIL();
  } catch (const MappingError& e) {
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos);
  }
}

TEST_F(TempDir, GridFileKeepsEveryClusterInItsCell) {
  // Cells scattered over a few tiles (also across zero), some with 2 or 3 clusters.
  CloudMapParams keep_all;
  keep_all.min_cluster_points = 1;
  keep_all.min_cluster_frames = 1;
  CloudMap map(keep_all);
  std::vector<cv::Point3f> xyz;
  for (int i = 0; i < 60; ++i) {
    const float x = -2.0f + 0.137f * static_cast<float>(i), y = 1.5f - 0.071f * static_cast<float>(i * i % 17);
    for (int k = 0; k <= i % 3; ++k) xyz.emplace_back(x, y, 0.3f * static_cast<float>(i % 5) + 0.5f * static_cast<float>(k));
  }
  map.insert(cloudOf(xyz), kIdentity);
  const std::string path = (dir_ / "cloud_grid.ply").string();
  const auto stats = satloc::mapping::writeGridPly(path, map);
  auto key = [](const MapPoint& m) {
    return std::make_tuple(std::lround(std::floor(m.xyz.x() / 0.05)), std::lround(std::floor(m.xyz.y() / 0.05)),
                           std::lround(m.xyz.z() * 1000.0f));
  };
  std::vector<std::tuple<long, long, long>> written, read;
  for (const MapPoint& m : map.points()) written.push_back(key(m));
  for (const MapPoint& m : satloc::mapping::readGridPly(path)) read.push_back(key(m));
  std::sort(written.begin(), written.end());
  std::sort(read.begin(), read.end());
  ASSERT_EQ(stats.clusters, written.size());
  EXPECT_GT(stats.tiles, 3u);
  ASSERT_EQ(read.size(), written.size());
  for (size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(std::get<0>(read[i]), std::get<0>(written[i]));
    EXPECT_EQ(std::get<1>(read[i]), std::get<1>(written[i]));
    EXPECT_NEAR(std::get<2>(read[i]), std::get<2>(written[i]), 1);  // z to the mm
  }
}

/// A 4 x 4 satellite grid at 0.25 m with its lower-left corner at (0, 0): a 20 x 20 canvas.
satloc::geo::GridGeometry satelliteGrid() {
  satloc::geo::GridGeometry g;
  g.width = g.height = 4;
  g.resolution = 0.25;
  g.origin = {0.0, 0.0};
  return g;
}

TEST(Overlay, KeepsTheLowestZ) {
  OverlayCanvas canvas(satelliteGrid());
  ASSERT_EQ(canvas.grid().width, 20);
  // Pixel (col 2, row 17) holds x in [0.10, 0.15), y in [0.10, 0.15).
  canvas.paste(cloudOf({{0.12f, 0.12f, 0.9f}}, {200, 0, 0}), kIdentity, kIdentity, nullptr);  // a car roof
  const std::vector<uint8_t> road = {1};
  canvas.paste(cloudOf({{0.13f, 0.11f, 0.0f}}, {50, 50, 50}), kIdentity, kIdentity, &road);     // the road
  const auto counts = canvas.paste(cloudOf({{0.11f, 0.14f, 1.2f}}, {0, 0, 200}), kIdentity, kIdentity);
  EXPECT_EQ(counts.higher, 1u);
  const auto px = canvas.at(2, 17);
  ASSERT_TRUE(px.has_value());
  EXPECT_FLOAT_EQ(px->z, 0.0f);
  EXPECT_EQ(px->bgr, cv::Vec3b(50, 50, 50));
  EXPECT_EQ(px->label, 1);
  EXPECT_EQ(canvas.knownPixels(), 1u);
  EXPECT_FALSE(canvas.at(3, 17).has_value());
}

TEST(Overlay, DropsPointsTooHighFarOutsideOrInvalid) {
  OverlayParams p;
  p.max_range_m = 0.5;
  p.max_height_m = 1.0;
  OverlayCanvas canvas(satelliteGrid(), p);
  Eigen::Isometry3d base = kIdentity;
  base.translation() = Eigen::Vector3d(0.5, 0.5, 0.0);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const auto c = canvas.paste(cloudOf({{0.5f, 0.5f, 1.5f}, {0.5f, 0.1f, 0.0f}, {nan, 0, 0}, {0.6f, 0.5f, 0.0f}}),
                              kIdentity, base);
  EXPECT_EQ(c.out_of_range, 1u);  // too high
  EXPECT_EQ(c.invalid, 1u);
  EXPECT_EQ(c.pasted, 2u);
  base.translation() = Eigen::Vector3d(-0.2, 0.5, 0.0);
  EXPECT_EQ(canvas.paste(cloudOf({{-0.1f, 0.5f, 0.0f}}), kIdentity, base).outside, 1u);
  const std::vector<uint8_t> wrong_labels(3, 0);
  EXPECT_THROW(canvas.paste(cloudOf({{0.5f, 0.5f, 0.0f}}), kIdentity, base, &wrong_labels), MappingError);
  EXPECT_THROW(OverlayCanvas(satelliteGrid(), [] { OverlayParams q; q.resolution = 0.07; return q; }()), MappingError);
}

TEST(Overlay, MemoryIsBoundedByMaxTiles) {
  satloc::geo::GridGeometry g = satelliteGrid();
  g.width = g.height = 120;  // 30 m: a 600 x 600 canvas, 3 x 3 tiles of 256 px
  OverlayParams p;
  p.max_tiles = 1;
  p.max_range_m = 100.0;
  OverlayCanvas canvas(g, p);
  const auto c = canvas.paste(cloudOf({{1.0f, 1.0f, 0.0f}, {29.0f, 29.0f, 0.0f}, {1.1f, 1.0f, 0.0f}}), kIdentity, kIdentity);
  EXPECT_EQ(c.pasted, 2u);   // the first tile's two points
  EXPECT_EQ(c.dropped, 1u);  // a second tile would exceed the bound
  EXPECT_EQ(canvas.tiles(), 1u);
}

TEST_F(TempDir, RenderBlendsOverTheSatelliteAndIsGeoreferenced) {
  OverlayParams p;
  p.margin_m = 0.05;  // one canvas pixel around the corridor
  OverlayCanvas canvas(satelliteGrid(), p);
  canvas.paste(cloudOf({{0.52f, 0.52f, 0.0f}}, {0, 0, 255}), kIdentity, kIdentity);  // col 10, row 9
  const cv::Mat satellite(4, 4, CV_8UC3, cv::Scalar(0, 100, 0));
  const auto image = canvas.render(satellite);
  ASSERT_EQ(image.bgr.size(), cv::Size(3, 3));
  EXPECT_EQ(image.bgr.at<cv::Vec3b>(1, 1), cv::Vec3b(255, 0, 0));    // the pasted pixel, BGR of red
  EXPECT_EQ(image.bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 100, 0));    // the upsampled satellite
  EXPECT_EQ(image.known.at<uchar>(1, 1), 255);
  EXPECT_EQ(cv::countNonZero(image.known), 1);
  EXPECT_NEAR(image.grid.origin.x(), 0.45, 1e-9);  // columns 9..11
  EXPECT_NEAR(image.grid.origin.y(), 0.45, 1e-9);  // rows 8..10 = y 0.45..0.60
  const std::string png = (dir_ / "overlay.png").string();
  satloc::mapping::writeOverlay(png, image, satloc::geo::GeoPoint{40.5, -74.4, 0.0});
  const cv::Mat back = cv::imread(png, cv::IMREAD_COLOR);
  ASSERT_FALSE(back.empty());
  EXPECT_EQ(cv::norm(back, image.bgr, cv::NORM_INF), 0.0);
  std::ifstream world((dir_ / "overlay.pgw").string());
  double a, d, b, e, c, f;
  world >> a >> d >> b >> e >> c >> f;
  EXPECT_DOUBLE_EQ(a, 0.05);
  EXPECT_DOUBLE_EQ(e, -0.05);
  EXPECT_NEAR(c, 0.475, 1e-9);  // centre of the upper-left pixel
  EXPECT_NEAR(f, 0.575, 1e-9);
  EXPECT_TRUE(fs::exists(dir_ / "overlay.yaml"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 3);
  EXPECT_THROW(satloc::mapping::writeOverlay(png, satloc::mapping::OverlayImage()), MappingError);
}

TEST_F(TempDir, StreamedOverlayEqualsTheRenderInAnyStrips) {
  satloc::geo::GridGeometry g = satelliteGrid();
  g.width = g.height = 80;  // 20 m: a 400 x 400 canvas over 2 x 2 tiles
  OverlayParams p;
  p.max_range_m = 100.0;
  p.margin_m = 0.5;
  OverlayCanvas canvas(g, p);
  canvas.paste(cloudOf({{3.02f, 4.02f, 0.0f}, {14.01f, 13.99f, 0.0f}, {12.81f, 12.79f, 0.0f}}, {0, 0, 255}), kIdentity,
               kIdentity);
  cv::Mat satellite(80, 80, CV_8UC3);
  cv::randu(satellite, 0, 255);
  const auto image = canvas.render(satellite);
  for (int strip : {1, 7, 256, 5000}) {
    const std::string png = (dir_ / ("overlay_" + std::to_string(strip) + ".png")).string();
    const auto grid = satloc::mapping::writeOverlay(png, canvas, satellite, std::nullopt, std::nullopt, strip);
    const cv::Mat back = cv::imread(png, cv::IMREAD_COLOR);
    ASSERT_EQ(back.size(), image.bgr.size()) << strip;
    EXPECT_EQ(cv::norm(back, image.bgr, cv::NORM_INF), 0.0) << strip;
    EXPECT_EQ(grid.width, image.grid.width);
    EXPECT_EQ(grid.height, image.grid.height);
    EXPECT_NEAR(grid.origin.x(), image.grid.origin.x(), 1e-9);
    EXPECT_NEAR(grid.origin.y(), image.grid.origin.y(), 1e-9);
    std::ifstream world(fs::path(png).replace_extension(".pgw").string());
    double a, d, b, e, c, f;
    world >> a >> d >> b >> e >> c >> f;
    EXPECT_NEAR(c, image.grid.origin.x() + 0.025, 1e-9);
    EXPECT_NEAR(f, image.grid.origin.y() + (image.grid.height - 0.5) * 0.05, 1e-9);
  }
  // The corridor: columns 60..280 and rows 120..319 (across the tile borders at 256), plus
  // 10 px of margin; (3.02, 4.02) is column 60, row 319.
  EXPECT_EQ(image.bgr.size(), cv::Size(241, 220));
  EXPECT_EQ(image.bgr.at<cv::Vec3b>(209, 10), cv::Vec3b(255, 0, 0));
  EXPECT_THROW(satloc::mapping::writeOverlay((dir_ / "x.png").string(), OverlayCanvas(g, p), satellite), MappingError);
}

TEST_F(TempDir, TrajectoryInterpolatesAndNamesBadRows) {
  const std::string path = (dir_ / "t.tum").string();
  const double s = std::sqrt(0.5);
  std::ofstream(path) << "# t x y z qx qy qz qw\n10.0 0 0 0 0 0 0 1\n11.0 2 4 0 0 0 " << s << " " << s << "\n";
  const auto traj = satloc::mapping::Trajectory::readTum(path);
  const auto mid = traj.at(10.5);
  ASSERT_TRUE(mid.has_value());
  EXPECT_NEAR(mid->translation().x(), 1.0, 1e-9);
  EXPECT_NEAR(mid->translation().y(), 2.0, 1e-9);
  EXPECT_NEAR(Eigen::AngleAxisd(mid->linear()).angle(), M_PI / 4, 1e-9);
  EXPECT_FALSE(traj.at(12.0).has_value());
  std::ofstream(path) << "10.0 0 0 0 0 0 0 1\n9.0 0 0 0 0 0 0 1\n";
  EXPECT_THROW(satloc::mapping::Trajectory::readTum(path), MappingError);
  std::ofstream(path) << "10.0 0 0 0 0 0 0\n";
  EXPECT_THROW(satloc::mapping::Trajectory::readTum(path), MappingError);
}

}  // namespace
