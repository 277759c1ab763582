// Winner selection of the coarse-to-fine SGM (satloc/stereo/bounded_sgm.h).
#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "satloc/stereo/bounded_sgm.h"
#include "sgm_stages.h"

namespace satloc::stereo {
namespace {

constexpr int16_t kInvalid16 = -16;  // StereoSGBM's invalid value in 1/16 px

/// 16 x the disparity lo + j refined by the parabola through j - 1, j, j + 1 (when inside).
int16_t refine(const int16_t* s, int lo, int j, int w) {
  const int d16 = 16 * (lo + j);
  if (j == 0 || j == w - 1) return static_cast<int16_t>(d16);
  const int a = s[j - 1], b = s[j], c = s[j + 1];
  const int curvature = std::max(a + c - 2 * b, 1);
  // Vertex offset (a - c) / (2 curvature) in 1/16 px, rounded (in float: an integer division
  // a pixel cost more than the rest of the selection).
  const float off = std::floor(8.0f * static_cast<float>(a - c) / static_cast<float>(curvature) + 0.5f);
  return static_cast<int16_t>(d16 + static_cast<int>(std::clamp(off, -8.0f, 8.0f)));
}

}  // namespace

namespace detail {

void Selection::row(const int16_t* row_sums, const SearchIntervals& intervals, int y, int16_t* disp) {
  const size_t cols = static_cast<size_t>(intervals.cols), row = static_cast<size_t>(y) * cols;
  right_cost_.assign(cols, INT32_MAX);
  right_disp_.assign(cols, -1);
  index_.resize(cols);
  best_.resize(cols);
  const int64_t first = intervals.start[row];
  kernels_.winners_row(row_sums, intervals.lo.data() + row, intervals.width.data() + row,
                       intervals.start.data() + row, intervals.cols, intervals.range, params_.uniqueness_ratio,
                       index_.data(), best_.data());
  for (int x = 0; x < intervals.cols; ++x) {
    disp[x] = kInvalid16;
    const size_t p = row + x;
    const int16_t* s = row_sums + (intervals.start[p] - first);
    const int lo = intervals.lo[p], w = intervals.width[p];
    const int j = index_[static_cast<size_t>(x)], best = best_[static_cast<size_t>(x)];
    if (j < 0) continue;
    disp[x] = refine(s, lo, j, w);
    // The right image's disparity: the cheapest left winner that lands on each right pixel.
    const int xr = x - (lo + j);
    if (xr >= 0 && best < right_cost_[static_cast<size_t>(xr)]) {
      right_cost_[static_cast<size_t>(xr)] = best;
      right_disp_[static_cast<size_t>(xr)] = lo + j;
    }
  }
  if (params_.lr_max_diff < 0) return;
  // A left disparity fails when the right disparities at both pixels it may land on (floor
  // and ceiling of x - d) exist and differ from it by more than lr_max_diff; one that lands
  // left of the right image (the left band) cannot be checked and stays.
  for (int x = 0; x < intervals.cols; ++x) {
    if (disp[x] < 0) continue;
    const int down = disp[x] >> 4, up = (disp[x] + 15) >> 4;
    auto disagrees = [&](int d) {
      const int xr = x - d;
      if (xr < 0 || xr >= intervals.cols) return false;  // no right pixel to check against
      const int r = right_disp_[static_cast<size_t>(xr)];
      return r >= 0 && std::abs(r - d) > params_.lr_max_diff;
    };
    if (disagrees(down) && disagrees(up)) disp[x] = kInvalid16;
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
