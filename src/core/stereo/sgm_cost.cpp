// Census transform and matching costs of the coarse-to-fine SGM (satloc/stereo/bounded_sgm.h).
#include <algorithm>

#include <opencv2/core.hpp>

#include "satloc/stereo/bounded_sgm.h"
#include "sgm_kernels.h"

namespace satloc::stereo {
namespace {

constexpr int kHalfW = 4, kHalfH = 3;  // the census window: 9 x 7

/// Adds the comparisons of one row of the padded image against the centres to `bits`.
void censusRow(const uint8_t* centre, const uint8_t* neighbour, int cols, int shift, uint32_t* bits) {
  for (int x = 0; x < cols; ++x)
    bits[x] |= static_cast<uint32_t>(neighbour[x] < centre[x]) << shift;
}

}  // namespace

cv::Mat censusTransform(const cv::Mat& grey) {
  CV_Assert(grey.type() == CV_8UC1 && !grey.empty());
  cv::Mat padded;
  cv::copyMakeBorder(grey, padded, kHalfH, kHalfH, kHalfW, kHalfW, cv::BORDER_REPLICATE);
  cv::Mat census(grey.size(), CV_32SC1, cv::Scalar(0));
  for (int y = 0; y < grey.rows; ++y) {
    const uint8_t* centre = padded.ptr<uint8_t>(y + kHalfH) + kHalfW;
    auto* bits = reinterpret_cast<uint32_t*>(census.ptr<int32_t>(y));
    int shift = 0;
    // Every other pixel of the window: rows -3, -1, 1, 3 at columns -4 .. 4 step 2, and the
    // centre row at -4, -2, 2, 4 (24 neighbours over the 9 x 7 support).
    for (int dy = -kHalfH; dy <= kHalfH; ++dy) {
      if (dy % 2 == 0 && dy != 0) continue;
      for (int dx = -kHalfW; dx <= kHalfW; dx += 2) {
        if (dy == 0 && dx == 0) continue;
        censusRow(centre, padded.ptr<uint8_t>(y + kHalfH + dy) + kHalfW + dx, grey.cols, shift++, bits);
      }
    }
  }
  return census;
}

void matchingCosts(const cv::Mat& census_left, const cv::Mat& census_right, int first_row,
                   const SearchIntervals& intervals, std::vector<uint8_t>* costs, bool scalar_reference) {
  CV_Assert(census_left.type() == CV_32SC1 && census_right.type() == CV_32SC1 &&
            census_left.size() == census_right.size() && census_left.cols == intervals.cols &&
            first_row >= 0 && first_row + intervals.rows <= census_left.rows);
  costs->resize(static_cast<size_t>(intervals.total()));
  const detail::SgmKernels& kernels = detail::sgmKernels(scalar_reference);
  for (int y = 0; y < intervals.rows; ++y) {
    const size_t p = static_cast<size_t>(y) * intervals.cols;
    kernels.cost_row(reinterpret_cast<const uint32_t*>(census_left.ptr<int32_t>(first_row + y)),
            reinterpret_cast<const uint32_t*>(census_right.ptr<int32_t>(first_row + y)), intervals.cols,
            intervals.lo.data() + p, intervals.width.data() + p, costs->data() + intervals.start[p]);
  }
}

}  // namespace satloc::stereo
