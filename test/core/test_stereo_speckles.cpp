// The speckle filter (satloc/stereo/speckles.h) against OpenCV's cv::filterSpeckles, whose
// result it must give pixel for pixel, and on a case small enough to count by hand.
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "satloc/stereo/speckles.h"

using satloc::stereo::removeSpeckles;
using satloc::stereo::SpeckleWorkspace;

namespace {

// Piecewise-constant patches of disparity (1/16 px) with noise, thin structures and holes:
// regions of every size, joined and split by the tolerance.
cv::Mat randomDisparity(int rows, int cols, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat d(rows, cols, CV_16SC1);
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x) d.at<int16_t>(y, x) = static_cast<int16_t>(16 * ((x / 7 + y / 5) % 9));
  for (int k = 0; k < rows * cols / 3; ++k) {
    const int y = rng.uniform(0, rows), x = rng.uniform(0, cols);
    const int r = rng.uniform(0, 10);
    d.at<int16_t>(y, x) = r < 3 ? int16_t{-16} : static_cast<int16_t>(d.at<int16_t>(y, x) + rng.uniform(-40, 41));
  }
  return d;
}

}  // namespace

TEST(RemoveSpeckles, GivesOpenCvsResultPixelForPixel) {
  SpeckleWorkspace ws;  // one workspace for all: buffers kept between images must not leak
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    const cv::Mat d = randomDisparity(37 + 11 * static_cast<int>(seed), 53 + 7 * static_cast<int>(seed), seed);
    for (int max_size : {1, 4, 25, 100})
      for (int max_diff : {0, 16, 32}) {
        cv::Mat expected = d.clone(), got = d.clone();
        cv::filterSpeckles(expected, -16, max_size, max_diff);
        removeSpeckles(got, -16, max_size, max_diff, &ws);
        EXPECT_EQ(cv::countNonZero(expected != got), 0)
            << "seed " << seed << ", max_size " << max_size << ", max_diff " << max_diff;
        if (max_size == 25 && max_diff == 16) {
          EXPECT_GT(cv::countNonZero(got != d), 0);  // it removed some
        }
      }
  }
}

TEST(RemoveSpeckles, RemovesRegionsUpToTheSizeAndJoinsThemThroughTheirNeighbours) {
  // A 3-pixel L (joined vertically and horizontally) and a 2-pixel bar apart from it, in an
  // invalid image; the L's pixels differ by 16, within a max_diff of 16, not of 15.
  cv::Mat d(4, 6, CV_16SC1, cv::Scalar(-16));
  d.at<int16_t>(0, 0) = 32;
  d.at<int16_t>(1, 0) = 48;
  d.at<int16_t>(1, 1) = 32;
  d.at<int16_t>(3, 4) = d.at<int16_t>(3, 5) = 80;
  SpeckleWorkspace ws;
  cv::Mat a = d.clone();
  removeSpeckles(a, -16, 2, 16, &ws);  // the bar goes, the L (3 pixels) stays
  EXPECT_EQ(a.at<int16_t>(3, 4), -16);
  EXPECT_EQ(a.at<int16_t>(0, 0), 32);
  EXPECT_EQ(a.at<int16_t>(1, 1), 32);
  cv::Mat b = d.clone();
  removeSpeckles(b, -16, 2, 15, &ws);  // the L falls apart into single pixels: all go
  EXPECT_EQ(cv::countNonZero(b != -16), 0);
  cv::Mat c = d.clone();
  removeSpeckles(c, -16, 0, 16, &ws);  // max_size 0: nothing
  EXPECT_EQ(cv::countNonZero(c != d), 0);
}
