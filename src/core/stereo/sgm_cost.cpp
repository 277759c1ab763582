// Census transform and matching costs of the coarse-to-fine SGM (satloc/stereo/bounded_sgm.h).
#include <algorithm>

#include <opencv2/core.hpp>

#include "satloc/stereo/bounded_sgm.h"
#include "sgm_kernels.h"

namespace satloc::stereo {
namespace {

constexpr int kHalfW = 4, kHalfH = 3;  // the census window: 9 x 7

}  // namespace

cv::Mat censusTransform(const cv::Mat& grey) {
  CV_Assert(grey.type() == CV_8UC1 && !grey.empty());
  cv::Mat padded;
  cv::copyMakeBorder(grey, padded, kHalfH, kHalfH, kHalfW, kHalfW, cv::BORDER_REPLICATE);
  cv::Mat census(grey.size(), CV_32SC1);
  const detail::SgmKernels& kernels = detail::sgmKernels();
  std::vector<uint8_t> planes(3 * static_cast<size_t>(grey.cols));
  for (int y = 0; y < grey.rows; ++y) {
    // Every other pixel of the window: rows -3, -1, 1, 3 at columns -4 .. 4 step 2, and the
    // centre row at -4, -2, 2, 4 (24 neighbours over the 9 x 7 support).
    const uint8_t* rows[2 * kHalfH + 1];
    for (int i = 0; i <= 2 * kHalfH; ++i) rows[i] = padded.ptr<uint8_t>(y + i) + kHalfW;
    kernels.census_row(rows, grey.cols, planes.data(), reinterpret_cast<uint32_t*>(census.ptr<int32_t>(y)));
  }
  return census;
}

void matchingCosts(const cv::Mat& census_left, const cv::Mat& census_right, int first_row,
                   const SearchIntervals& intervals, std::vector<uint8_t>* costs, bool scalar_reference,
                   int outside_before, int outside_cost) {
  CV_Assert(outside_before >= 0 && outside_cost >= 0 && outside_cost <= 24);
  CV_Assert(census_left.type() == CV_32SC1 && census_right.type() == CV_32SC1 &&
            census_left.size() == census_right.size() && census_left.cols == intervals.cols &&
            first_row >= 0 && first_row + intervals.rows <= census_left.rows);
  costs->resize(static_cast<size_t>(intervals.total()));
  const detail::SgmKernels& kernels = detail::sgmKernels(scalar_reference);
  // The right row reversed: a pixel's disparities then read it in ascending order.
  std::vector<uint32_t> reversed(static_cast<size_t>(intervals.cols));
  for (int y = 0; y < intervals.rows; ++y) {
    const size_t p = static_cast<size_t>(y) * intervals.cols;
    const auto* right = reinterpret_cast<const uint32_t*>(census_right.ptr<int32_t>(first_row + y));
    std::reverse_copy(right, right + intervals.cols, reversed.begin());
    kernels.cost_row(reinterpret_cast<const uint32_t*>(census_left.ptr<int32_t>(first_row + y)), reversed.data(),
                     intervals.cols, intervals.lo.data() + p, intervals.width.data() + p, outside_before,
                     static_cast<uint8_t>(outside_cost), costs->data() + intervals.start[p]);
  }
}

}  // namespace satloc::stereo
