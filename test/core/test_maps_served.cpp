// The served layers of a synthetic bundle, their disk cache and the rviz previews.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "satloc/maps/served_map.h"

namespace fs = std::filesystem;
using namespace satloc::maps;

namespace {

/// A 0.1 m/px bundle: a dark road band with a bright centre line, on grey ground.
class ServedMapTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("satloc_served_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "bundle");
    cv::Mat sat(100, 160, CV_8UC3, cv::Scalar(120, 120, 120));
    sat.rowRange(30, 70).setTo(cv::Scalar(70, 70, 70));
    sat.rowRange(49, 51).setTo(cv::Scalar(230, 230, 230));
    cv::imwrite((dir_ / "bundle/satellite.png").string(), sat);
    cv::Mat road(100, 160, CV_8UC1, cv::Scalar(255));
    road.rowRange(30, 70).setTo(0);
    cv::imwrite((dir_ / "bundle/road.png").string(), road);
    writeYaml("");
  }
  void TearDown() override { fs::remove_all(dir_); }
  void writeYaml(const std::string& extra) {
    std::ofstream((dir_ / "bundle/map.yaml").string())
        << "satellite: satellite.png\nroad: road.png\nresolution: 0.1\norigin: [0, 0, 0]\n"
        << "geo_origin: {lat: 40.5, lon: -74.4}\n" << extra;
  }
  std::string bundle() const { return (dir_ / "bundle").string(); }
  std::string cache() const { return (dir_ / "cache").string(); }
  fs::path dir_;
};

}  // namespace

TEST_F(ServedMapTest, BuildsEveryLayerWithKnownValues) {
  LayerParams params;
  params.distance_max_m = 4.5;
  const ServedMap map = loadServedMap(bundle(), {}, params, "");
  ASSERT_EQ(map.layers.size(), 5u);
  const cv::Mat& f = map.layers.at("satellite_features");
  EXPECT_EQ(f.at<int8_t>(50, 80), 100);
  EXPECT_EQ(f.at<int8_t>(40, 80), 0);
  EXPECT_EQ(cv::countNonZero(f == 100), 2 * 160);
  const cv::Mat& d = map.layers.at("satellite_features_distance");
  EXPECT_EQ(d.at<int8_t>(50, 80), 0);
  EXPECT_EQ(d.at<int8_t>(59, 80), 20);   // 0.9 m of 4.5 m
  EXPECT_EQ(d.at<int8_t>(0, 80), 100);   // 4.9 m: clipped at 4.5 m
  const cv::Mat& rl = map.layers.at("road_likelihood");
  EXPECT_EQ(rl.at<int8_t>(40, 10), 100);
  EXPECT_EQ(rl.at<int8_t>(0, 10), 37);  // 3 m from the road: 100 exp(-3 / 3)
}

TEST_F(ServedMapTest, TheCacheIsReusedOnlyForTheSameInputsAndParameters) {
  LayerParams params;
  bool cached = true;
  const ServedMap first = loadServedMap(bundle(), {}, params, cache(), &cached);
  EXPECT_FALSE(cached);
  const ServedMap second = loadServedMap(bundle(), {}, params, cache(), &cached);
  EXPECT_TRUE(cached);
  EXPECT_EQ(second.grid.width, first.grid.width);
  EXPECT_DOUBLE_EQ(second.geo_origin.lat, 40.5);
  for (const auto& [name, layer] : first.layers) {
    EXPECT_EQ(cv::countNonZero(second.layers.at(name) != layer), 0) << name;
  }
  EXPECT_EQ(cv::countNonZero(cv::Mat(second.satellite_image != first.satellite_image).reshape(1)), 0);

  params.road_lambda_m = 5.0;
  loadServedMap(bundle(), {}, params, cache(), &cached);
  EXPECT_FALSE(cached) << "a parameter changed";
  writeYaml("# edited\n");
  loadServedMap(bundle(), {}, params, cache(), &cached);
  EXPECT_FALSE(cached) << "the YAML changed";
}

TEST_F(ServedMapTest, ADamagedCacheIsRebuiltWithAWarning) {
  const LayerParams params;
  loadServedMap(bundle(), {}, params, cache());
  const std::string file = cache() + "/" + servedMapKey(bundle(), {}, params) + ".slmap";
  ASSERT_TRUE(fs::exists(file));
  fs::resize_file(file, fs::file_size(file) / 2);
  EXPECT_FALSE(readServedMap(file).has_value());
  bool cached = true;
  const ServedMap map = loadServedMap(bundle(), {}, params, cache(), &cached);
  EXPECT_FALSE(cached);
  ASSERT_FALSE(map.warnings.empty());
  EXPECT_NE(map.warnings.back().find("damaged map cache"), std::string::npos);
  EXPECT_TRUE(readServedMap(file).has_value()) << "rewritten";
}

TEST_F(ServedMapTest, AnUnwritableCacheIsOnlyAWarning) {
  std::ofstream(cache()) << "a file where the cache folder should be";
  const ServedMap map = loadServedMap(bundle(), {}, LayerParams(), cache());
  EXPECT_EQ(map.layers.size(), 5u);
  ASSERT_FALSE(map.warnings.empty());
  EXPECT_NE(map.warnings.back().find("cannot write the map cache"), std::string::npos);
}

TEST(Preview, ShrinksByWholeBlocksKeepingTheOrigin) {
  cv::Mat layer(70, 100, CV_8SC1, cv::Scalar(10));
  layer(cv::Rect(0, 66, 4, 4)).setTo(50);  // the bottom-left block
  layer(cv::Rect(96, 0, 4, 2)).setTo(-1);   // cropped away (top-right remainder rows)
  int factor = 0;
  const cv::Mat small = previewLayer(layer, 30, &factor);
  EXPECT_EQ(factor, 4);
  EXPECT_EQ(small.rows, 17);
  EXPECT_EQ(small.cols, 25);
  EXPECT_EQ(small.at<int8_t>(16, 0), 50);
  EXPECT_EQ(small.at<int8_t>(0, 24), 10);
  EXPECT_EQ(previewLayer(layer, 200, &factor).rows, 70);
  EXPECT_EQ(factor, 1);
}

TEST(Preview, AveragesEachBlockAndMarksMostlyUnknownBlocksUnknown) {
  cv::Mat layer(8, 8, CV_8SC1, cv::Scalar(10));
  layer.at<int8_t>(0, 0) = -1;                       // block (0,0): (15 * 10 - 1) / 16 = 9.31
  layer(cv::Rect(4, 0, 4, 4)).setTo(-1);             // block (0,1): 12 unknown, 4 cells of 2
  layer(cv::Rect(4, 0, 4, 1)).setTo(2);              //   mean -0.25: unknown
  layer(cv::Rect(0, 4, 4, 4)).setTo(100);            // block (1,0): 100
  layer(cv::Rect(4, 4, 2, 4)).setTo(60);             // block (1,1): (8 * 60 + 8 * 10) / 16 = 35
  int factor = 0;
  const cv::Mat small = previewLayer(layer, 2, &factor);
  ASSERT_EQ(factor, 4);
  ASSERT_EQ(small.size(), cv::Size(2, 2));
  EXPECT_EQ(small.at<int8_t>(0, 0), 9);
  EXPECT_EQ(small.at<int8_t>(0, 1), -1);
  EXPECT_EQ(small.at<int8_t>(1, 0), 100);
  EXPECT_EQ(small.at<int8_t>(1, 1), 35);
}
