// Winner selection of the coarse-to-fine SGM (satloc/stereo/bounded_sgm.h).
#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "satloc/stereo/bounded_sgm.h"
#include "sgm_stages.h"

namespace satloc::stereo {
namespace {

constexpr int16_t kInvalid16 = -16;  // StereoSGBM's invalid value in 1/16 px

/// Sub-pixel offsets (1/16 px) of the winners from the parabola through each winner's sum
/// `best` and its neighbours' `around` (pairs): the vertex (a - c) / (2 curvature), rounded.
/// The winner is the least of the three, so |a - c| <= curvature and the offset lies in
/// [-8, 8]. Written for the compiler to vectorize with the baseline ISA (no vector floor
/// there: a truncation, corrected below zero); in float because an integer division a
/// pixel cost more than the rest of the selection.
void parabolaOffsets(const int16_t* best, const int16_t* around, int n, int16_t* offset) {
  for (int x = 0; x < n; ++x) {
    const int a = around[2 * x], b = best[x], c = around[2 * x + 1];
    const int curvature = std::max(a + c - 2 * b, 1);
    const float v = 8.0f * static_cast<float>(a - c) / static_cast<float>(curvature) + 0.5f;
    const int t = static_cast<int>(v);  // towards 0
    offset[x] = static_cast<int16_t>(t - (static_cast<float>(t) > v ? 1 : 0));
  }
}

}  // namespace

namespace detail {

void Selection::row(const int16_t* row_sums, const SearchIntervals& intervals, int y, int16_t* disp) {
  const size_t cols = static_cast<size_t>(intervals.cols), row = static_cast<size_t>(y) * cols;
  // One slot past the row's right pixels takes what has no right pixel (no branches on the
  // data: which pixels have a winner is data, and mispredictions cost more than the work).
  right_cost_.assign(cols + 1, INT32_MAX);
  right_disp_.assign(cols + 1, -1);
  index_.resize(cols);
  best_.resize(cols);
  around_.resize(2 * cols);
  offset_.resize(cols);
  kernels_.winners_row(row_sums, intervals.lo.data() + row, intervals.width.data() + row,
                       intervals.start.data() + row, intervals.cols, intervals.range, params_.uniqueness_ratio,
                       index_.data(), best_.data(), around_.data());
  parabolaOffsets(best_.data(), around_.data(), intervals.cols, offset_.data());
  const int16_t* lo_of = intervals.lo.data() + row;
  const int n = intervals.cols;
  for (int x = 0; x < n; ++x) {
    const int j = index_[static_cast<size_t>(x)], best = best_[static_cast<size_t>(x)], d = lo_of[x] + j;
    disp[x] = j < 0 ? kInvalid16 : static_cast<int16_t>(16 * d + offset_[static_cast<size_t>(x)]);
    // The right image's disparity: the cheapest left winner that lands on each right pixel
    // (the first of equals).
    const int xr = x - d;
    const size_t slot = (j >= 0) & (xr >= 0) ? static_cast<size_t>(xr) : cols;
    const int cost = right_cost_[slot], owner = right_disp_[slot];
    const bool better = best < cost;
    right_cost_[slot] = better ? best : cost;
    right_disp_[slot] = better ? d : owner;
  }
  right_disp_[cols] = -1;
  if (params_.lr_max_diff < 0) return;
  // A left disparity fails when the right disparities at both pixels it may land on (floor
  // and ceiling of x - d) exist and differ from it by more than lr_max_diff; one that lands
  // left of the right image (the left band) cannot be checked and stays.
  const int max_diff = params_.lr_max_diff;
  for (int x = 0; x < n; ++x) {
    const int v = disp[x], down = v >> 4, up = (v + 15) >> 4;
    auto disagrees = [&](int d) {
      const int xr = x - d;
      const int r = right_disp_[(xr >= 0) & (xr < n) ? static_cast<size_t>(xr) : cols];  // -1: nothing to check
      return (r >= 0) & (std::abs(r - d) > max_diff);
    };
    disp[x] = (v >= 0) & disagrees(down) & disagrees(up) ? kInvalid16 : static_cast<int16_t>(v);
  }
}

}  // namespace detail

cv::Mat selectDisparities(const std::vector<int16_t>& sums, const SearchIntervals& intervals,
                          const SelectionParams& params, bool scalar_reference) {
  CV_Assert(static_cast<int64_t>(sums.size()) == intervals.total());
  cv::Mat out(intervals.rows, intervals.cols, CV_16SC1);
  detail::Selection selection(params, scalar_reference);
  for (int y = 0; y < intervals.rows; ++y)
    selection.row(sums.data() + intervals.start[static_cast<size_t>(y) * intervals.cols], intervals, y,
                  out.ptr<int16_t>(y));
  return out;
}

}  // namespace satloc::stereo
