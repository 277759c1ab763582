// Known answers for the derived map layers: features, I_MDT and I_RD.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "satloc/maps/layers.h"
#include "satloc/maps/occupancy.h"

using namespace satloc::maps;

TEST(Layers, DistanceToASingleLineIsEuclidean) {
  cv::Mat line(120, 160, CV_8UC1, cv::Scalar(0));
  line.col(50).setTo(255);
  const double res = 0.25;
  const cv::Mat d = distanceToMask(line, res, 1e6);
  for (int r = 0; r < line.rows; r += 7) {
    for (int c = 0; c < line.cols; c += 3) {
      EXPECT_NEAR(d.at<float>(r, c), std::abs(c - 50) * res, 0.5 * res) << r << "," << c;
    }
  }
  // A single point: the distance is radial.
  cv::Mat point(101, 101, CV_8UC1, cv::Scalar(0));
  point.at<uint8_t>(50, 50) = 255;
  const cv::Mat dp = distanceToMask(point, 1.0, 1e6);
  for (int r = 0; r < 101; r += 5) {
    for (int c = 0; c < 101; c += 5) {
      EXPECT_NEAR(dp.at<float>(r, c), std::hypot(r - 50, c - 50), 0.5);
    }
  }
}

TEST(Layers, DistanceIsClippedAndEmptyMasksAreFar) {
  cv::Mat mask(10, 40, CV_8UC1, cv::Scalar(0));
  mask.col(0).setTo(255);
  const cv::Mat d = distanceToMask(mask, 1.0, 5.0);
  EXPECT_FLOAT_EQ(d.at<float>(3, 30), 5.0f);
  EXPECT_FLOAT_EQ(d.at<float>(3, 2), 2.0f);
  const cv::Mat none = distanceToMask(cv::Mat(10, 40, CV_8UC1, cv::Scalar(0)), 1.0, 5.0);
  EXPECT_EQ(cv::countNonZero(none != 5.0f), 0);
}

TEST(Layers, RoadLikelihoodIsOneOnTheRoadAndDecaysExponentially) {
  cv::Mat road(50, 200, CV_8UC1, cv::Scalar(0));
  road.colRange(20, 30).setTo(255);
  const double res = 0.5, lambda = 3.0, floor = 1e-3;
  const cv::Mat l = roadLikelihood(road, res, lambda, floor);
  EXPECT_FLOAT_EQ(l.at<float>(10, 25), 1.0f);
  for (int c = 30; c < 200; ++c) {
    const double d = (c - 29) * res;
    EXPECT_NEAR(l.at<float>(10, c), std::max(std::exp(-d / lambda), floor), 1e-5) << c;
  }
  double lo, hi;
  cv::minMaxLoc(l, &lo, &hi);
  EXPECT_GE(lo, floor);
  EXPECT_LE(hi, 1.0);
}

namespace {

/// A grey road (80) 7 m wide across a 0.1 m/px image, with a 0.15 m bright lane line (220)
/// on it, a bright building roof (230) off the road, and a dark tar patch (20) on it.
struct SyntheticRoad {
  SyntheticRoad() : grey(200, 300, CV_8UC1, cv::Scalar(120)), road(200, 300, CV_8UC1, cv::Scalar(0)) {
    road.rowRange(65, 135).setTo(255);
    grey.rowRange(65, 135).setTo(80);
    grey.rowRange(99, 101).setTo(220);                    // the lane line
    grey(cv::Rect(10, 10, 60, 30)).setTo(230);            // a roof, off the road
    grey(cv::Rect(200, 110, 4, 4)).setTo(20);             // a tar patch
  }
  cv::Mat grey, road;
  double res = 0.1;
};

}  // namespace

TEST(Layers, TopHatFindsTheMarkingOnlyOnTheRoad) {
  SyntheticRoad s;
  FeatureParams p;
  p.mode = FeatureParams::Mode::kTopHat;
  const cv::Mat region = featureRegion(s.road, s.grey.size(), s.res, p.region_margin_m);
  const cv::Mat f = thresholdFeatures(s.grey, region, cv::Mat(), s.res, p);
  EXPECT_EQ(cv::countNonZero(f.rowRange(99, 101)), 2 * 300);   // the whole line
  EXPECT_EQ(cv::countNonZero(f) , 2 * 300);                     // and nothing else
  EXPECT_EQ(f.at<uint8_t>(20, 30), 0);                          // the roof is outside the region

  p.dark_features = true;
  const cv::Mat fd = thresholdFeatures(s.grey, region, cv::Mat(), s.res, p);
  EXPECT_EQ(cv::countNonZero(fd(cv::Rect(200, 110, 4, 4))), 16);  // the tar patch
}

TEST(Layers, GlobalThresholdIsThePapersRule) {
  SyntheticRoad s;
  FeatureParams p;
  p.mode = FeatureParams::Mode::kGlobal;
  p.global_threshold = 190;
  const cv::Mat everywhere = thresholdFeatures(s.grey, cv::Mat(), cv::Mat(), s.res, p);
  EXPECT_EQ(cv::countNonZero(everywhere), 2 * 300 + 60 * 30);  // line and roof
  const cv::Mat region = featureRegion(s.road, s.grey.size(), s.res, 1.0);
  EXPECT_EQ(cv::countNonZero(thresholdFeatures(s.grey, region, cv::Mat(), s.res, p)), 2 * 300);
}

TEST(Layers, SpecklesAndUnknownBordersAreDropped) {
  cv::Mat grey(100, 100, CV_8UC1, cv::Scalar(80));
  grey.at<uint8_t>(50, 50) = 250;                         // one bright pixel: 0.01 m2
  grey(cv::Rect(20, 20, 3, 3)).setTo(250);                // 0.09 m2
  FeatureParams p;
  p.min_area_m2 = 0.05;
  cv::Mat f = thresholdFeatures(grey, cv::Mat(), cv::Mat(), 0.1, p);
  EXPECT_EQ(f.at<uint8_t>(50, 50), 0);
  EXPECT_EQ(cv::countNonZero(f), 9);
  cv::Mat valid(100, 100, CV_8UC1, cv::Scalar(255));
  valid.colRange(0, 23).setTo(0);                         // the 3x3 blob borders unknown pixels
  f = thresholdFeatures(grey, cv::Mat(), valid, 0.1, p);
  EXPECT_EQ(cv::countNonZero(f), 0);
}

TEST(Layers, OccupancyEncodings) {
  cv::Mat values = (cv::Mat_<float>(1, 5) << -1.0f, 0.0f, 2.5f, 10.0f, 30.0f);
  const cv::Mat layer = scaledLayer(values, 10.0, cv::Mat());
  EXPECT_EQ(layer.at<int8_t>(0, 0), 0);
  EXPECT_EQ(layer.at<int8_t>(0, 2), 25);
  EXPECT_EQ(layer.at<int8_t>(0, 3), 100);
  EXPECT_EQ(layer.at<int8_t>(0, 4), 100);
  cv::Mat valid = (cv::Mat_<uint8_t>(1, 5) << 255, 255, 0, 255, 255);
  EXPECT_EQ(scaledLayer(values, 10.0, valid).at<int8_t>(0, 2), -1);
  const cv::Mat mask = (cv::Mat_<uint8_t>(1, 5) << 0, 255, 255, 0, 1);
  const cv::Mat m = maskLayer(mask, valid);
  EXPECT_EQ(m.at<int8_t>(0, 1), 100);
  EXPECT_EQ(m.at<int8_t>(0, 2), -1);
  EXPECT_EQ(m.at<int8_t>(0, 3), 0);
  EXPECT_EQ(m.at<int8_t>(0, 4), 100);
}
