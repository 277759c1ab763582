#pragma once
/// @file
/// The speckle filter of a disparity image: OpenCV's cv::filterSpeckles (the same regions and
/// the same result), by union-find over runs instead of a flood fill from every pixel. A
/// region is a 4-connected set of valid pixels whose neighbours differ by at most max_diff;
/// regions of at most max_size pixels are set invalid. Written here for speed: OpenCV's
/// flood fill, one pixel at a time, was a large share of the coarse-to-fine SGM's CPU (the
/// figures are in issue 27's notes); the test checks the result against cv::filterSpeckles.

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace satloc::stereo {

/// Buffers of removeSpeckles(), kept from one image to the next.
struct SpeckleWorkspace {
  std::vector<int32_t> run_of[2];  ///< the run of each pixel of the previous and current row, or -1
  std::vector<int32_t> parent;     ///< union-find over runs
  std::vector<int32_t> pixels;     ///< pixels of each run, then of each region (at its root)
  std::vector<int32_t> row, begin, end;  ///< where each run lies: row, columns [begin, end)
};

/// Sets `invalid` in every region of at most `max_size` pixels of a CV_16SC1 disparity
/// (pixels equal to `invalid` belong to none). max_size <= 0 removes nothing.
void removeSpeckles(cv::Mat& disp16, int16_t invalid, int max_size, int max_diff, SpeckleWorkspace* workspace);

}  // namespace satloc::stereo
