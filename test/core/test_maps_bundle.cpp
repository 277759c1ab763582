// Map bundle loading and validation on synthetic bundles with known content.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>

#include "satloc/maps/map_bundle.h"
#include "satloc/maps/map_error.h"
#include "satloc/maps/occupancy.h"

namespace fs = std::filesystem;
using satloc::maps::loadMapBundle;
using satloc::maps::MapBundle;
using satloc::maps::MapError;

namespace {

/// A temporary bundle folder: a 4x3 satellite (white, black top-left pixel), a road mask
/// with the middle row dark (road), and a map.yaml.
class BundleTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("satloc_bundle_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    cv::Mat sat(3, 4, CV_8UC3, cv::Scalar(255, 255, 255));
    sat.at<cv::Vec3b>(0, 0) = {0, 0, 0};
    cv::imwrite(path("satellite.png"), sat);
    cv::Mat road(3, 4, CV_8UC1, cv::Scalar(255));
    road.row(1).setTo(0);
    cv::imwrite(path("road.png"), road);
    writeYaml(kGoodYaml);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  void writeYaml(const std::string& text) const { std::ofstream(path("map.yaml")) << text; }

  /// Expects loading to fail with a message containing every one of `parts`.
  void expectError(std::initializer_list<std::string> parts, int max_side = 20000) const {
    try {
      loadMapBundle(dir_.string(), {max_side});
      FAIL() << "no MapError";
    } catch (const MapError& e) {
      for (const auto& part : parts) EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  }

  static constexpr const char* kGoodYaml =
      "satellite: satellite.png\nroad: road.png\nresolution: 0.5\n"
      "origin: [10.0, 20.0, 0.0]\ngeo_origin: {lat: 40.52, lon: -74.46, alt: 0.0}\n";
  fs::path dir_;
};

}  // namespace

TEST_F(BundleTest, LoadsAGoodBundle) {
  const MapBundle b = loadMapBundle(dir_.string());
  EXPECT_EQ(b.grid.width, 4);
  EXPECT_EQ(b.grid.height, 3);
  EXPECT_DOUBLE_EQ(b.grid.resolution, 0.5);
  EXPECT_DOUBLE_EQ(b.grid.origin.x(), 10.0);
  EXPECT_DOUBLE_EQ(b.geo_origin.lat, 40.52);
  ASSERT_TRUE(b.hasRoad());
  EXPECT_EQ(cv::countNonZero(b.road), 4);          // the dark middle row is road
  EXPECT_EQ(b.road.at<uint8_t>(1, 2), 255);
  EXPECT_EQ(cv::countNonZero(b.satellite_valid), 12);
  EXPECT_TRUE(b.warnings.empty());
  // Loading through the YAML path gives the same.
  EXPECT_EQ(loadMapBundle(path("map.yaml")).grid.width, 4);
}

TEST_F(BundleTest, RoadNegateFlipsThePolarity) {
  writeYaml(std::string(kGoodYaml) + "road_negate: true\n");
  EXPECT_EQ(cv::countNonZero(loadMapBundle(dir_.string()).road), 8);
}

TEST_F(BundleTest, OccupancyLayersFlipRowsAndScaleTo100) {
  const MapBundle b = loadMapBundle(dir_.string());
  const cv::Mat sat = satloc::maps::satelliteIntensityLayer(b);
  EXPECT_EQ(sat.at<int8_t>(0, 0), 0);
  EXPECT_EQ(sat.at<int8_t>(2, 3), 100);
  const std::vector<int8_t> data = satloc::maps::toOccupancyData(sat);
  ASSERT_EQ(data.size(), 12u);
  // Image row 0 (north) is the last grid row: the black pixel is cell (0, 2).
  EXPECT_EQ(data[2 * 4 + 0], 0);
  EXPECT_EQ(data[0], 100);
  const std::vector<int8_t> road = satloc::maps::toOccupancyData(satloc::maps::roadLayer(b));
  EXPECT_EQ(road[1 * 4 + 3], 100);
  EXPECT_EQ(road[0], 0);
}

TEST_F(BundleTest, AlphaMarksUnknownAndGreyAnd16BitAreAccepted) {
  cv::Mat rgba(3, 4, CV_8UC4, cv::Scalar(200, 200, 200, 255));
  rgba.at<cv::Vec4b>(2, 1)[3] = 0;
  cv::imwrite(path("satellite.png"), rgba);
  MapBundle b = loadMapBundle(dir_.string());
  EXPECT_EQ(cv::countNonZero(b.satellite_valid), 11);
  EXPECT_EQ(satloc::maps::satelliteIntensityLayer(b).at<int8_t>(2, 1), -1);

  cv::Mat grey16(3, 4, CV_16UC1, cv::Scalar(65535));
  grey16.at<uint16_t>(0, 0) = 257 * 10;
  cv::imwrite(path("satellite.png"), grey16);
  b = loadMapBundle(dir_.string());
  EXPECT_EQ(b.satellite.at<cv::Vec3b>(0, 0), cv::Vec3b(10, 10, 10));
  EXPECT_EQ(b.satellite.at<cv::Vec3b>(1, 1), cv::Vec3b(255, 255, 255));
}

TEST_F(BundleTest, MissingFilesAreNamed) {
  fs::remove(path("road.png"));
  expectError({"road.png", "no such file"});
  fs::remove(path("map.yaml"));
  expectError({"map.yaml", "no such file"});
}

TEST_F(BundleTest, CorruptAndTruncatedImagesAreNamed) {
  std::mt19937 rng(7);
  std::ofstream garbage(path("satellite.png"), std::ios::binary);
  for (int i = 0; i < 500; ++i) garbage.put(static_cast<char>(rng()));
  garbage.close();
  expectError({"satellite.png"});

  cv::Mat big(300, 400, CV_8UC3);
  cv::randu(big, 0, 255);
  std::vector<uchar> png;
  cv::imencode(".png", big, png);
  std::ofstream truncated(path("satellite.png"), std::ios::binary);
  truncated.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size() / 2));
  truncated.close();
  expectError({"satellite.png", "corrupt or truncated"});
}

// A VRT reads the files (or URLs) named inside it: a bundle opens PNG, JPEG and GeoTIFF only.
TEST_F(BundleTest, OtherGdalFormatsAreRefused) {
  std::ofstream(path("satellite.vrt"))
      << "<VRTDataset rasterXSize=\"4\" rasterYSize=\"3\"><VRTRasterBand dataType=\"Byte\" band=\"1\">"
         "<SimpleSource><SourceFilename relativeToVRT=\"1\">satellite.png</SourceFilename><SourceBand>1"
         "</SourceBand></SimpleSource></VRTRasterBand></VRTDataset>\n";
  std::string yaml = kGoodYaml;
  yaml.replace(yaml.find("satellite.png"), 13, "satellite.vrt");
  writeYaml(yaml);
  expectError({"satellite.vrt", "PNG, JPEG or GeoTIFF"});
}

TEST_F(BundleTest, SizeMismatchIsNamed) {
  cv::imwrite(path("road.png"), cv::Mat(5, 4, CV_8UC1, cv::Scalar(0)));
  expectError({"road.png", "4x5", "4x3"});
}

TEST_F(BundleTest, BadResolutionsAndTypesAreNamed) {
  const std::string tail = "origin: [10.0, 20.0, 0.0]\ngeo_origin: {lat: 40.52, lon: -74.46}\n";
  writeYaml("satellite: satellite.png\nresolution: 0\n" + tail);
  expectError({"map.yaml", "'resolution'", "> 0"});
  writeYaml("satellite: satellite.png\nresolution: -1\n" + tail);
  expectError({"'resolution'", "> 0"});
  writeYaml("satellite: satellite.png\nresolution: abc\n" + tail);
  expectError({"'resolution'", "a number", "abc"});
  writeYaml("satellite: satellite.png\nresolution: 0.5\norigin: 5\ngeo_origin: {lat: 1, lon: 2}\n");
  expectError({"'origin'", "list"});
  writeYaml("satellite: satellite.png\nresolution: 0.5\norigin: [1, 2, 0.3]\ngeo_origin: {lat: 1, lon: 2}\n");
  expectError({"'origin'", "yaw"});
  writeYaml("satellite: satellite.png\nresolution: 0.5\norigin: [1, 2, 0]\ngeo_origin: {lat: north, lon: 2}\n");
  expectError({"'geo_origin.lat'", "north"});
  writeYaml("satellite: [a, b]\nresolution: 0.5\n" + tail);
  expectError({"'satellite'"});
  writeYaml("resolution: 0.5\n" + tail);
  expectError({"'satellite'", "missing"});
  writeYaml("satellite: satellite.png\nresolution: 0.5\n");
  expectError({"'origin'", "missing"});
  writeYaml("satellite: satellite.png\nresolution: [0.5\n");
  expectError({"map.yaml", "not valid YAML"});
}

TEST_F(BundleTest, UnknownKeysWarnAndARoadIsOptional) {
  writeYaml("satellite: satellite.png\nresolution: 0.5\norigin: [0, 0, 0]\n"
            "geo_origin: {lat: 1, lon: 2}\nfree_thresh: 0.2\n");
  const MapBundle b = loadMapBundle(dir_.string());
  EXPECT_FALSE(b.hasRoad());
  ASSERT_EQ(b.warnings.size(), 2u);
  EXPECT_NE(b.warnings[0].find("free_thresh"), std::string::npos);
}

TEST_F(BundleTest, ImagesOverTheSizeLimitAreRefusedBeforeDecoding) {
  expectError({"satellite.png", "4x3", "limit of 3"}, 3);
}
