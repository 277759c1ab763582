// Winner selection of the coarse-to-fine SGM (satloc/stereo/bounded_sgm.h).
#include <algorithm>
#include <cstdlib>

#include "satloc/stereo/bounded_sgm.h"
#include "sgm_kernels.h"

namespace satloc::stereo {
namespace {

constexpr int16_t kInvalid16 = -16;  // StereoSGBM's invalid value in 1/16 px

/// 16 x the disparity lo + j refined by the parabola through j - 1, j, j + 1 (when inside).
int16_t refine(const int16_t* s, int lo, int j, int w) {
  const int d16 = 16 * (lo + j);
  if (j == 0 || j == w - 1) return static_cast<int16_t>(d16);
  const int a = s[j - 1], b = s[j], c = s[j + 1];
  const int curvature = std::max(a + c - 2 * b, 1);
  // Vertex offset (a - c) / (2 curvature) in 1/16 px, rounded half away from zero.
  const int num = 16 * (a - c);
  const int off = (num >= 0 ? num + curvature : num - curvature) / (2 * curvature);
  return static_cast<int16_t>(d16 + std::clamp(off, -8, 8));
}

}  // namespace

cv::Mat selectDisparities(const std::vector<int16_t>& sums, const SearchIntervals& intervals,
                          const SelectionParams& params, bool scalar_reference) {
  CV_Assert(static_cast<int64_t>(sums.size()) == intervals.total());
  cv::Mat out(intervals.rows, intervals.cols, CV_16SC1, cv::Scalar(kInvalid16));
  const detail::SgmKernels& kernels = detail::sgmKernels(scalar_reference);
  std::vector<int> right_cost(static_cast<size_t>(intervals.cols)), right_disp(right_cost.size());
  for (int y = 0; y < intervals.rows; ++y) {
    auto* disp = out.ptr<int16_t>(y);
    std::fill(right_cost.begin(), right_cost.end(), INT32_MAX);
    std::fill(right_disp.begin(), right_disp.end(), -1);
    for (int x = 0; x < intervals.cols; ++x) {
      const size_t p = static_cast<size_t>(y) * intervals.cols + x;
      const int16_t* s = sums.data() + intervals.start[p];
      const int lo = intervals.lo[p], w = intervals.width[p];
      int best = 0;
      const int j = kernels.winner(s, lo, w, intervals.range, params.uniqueness_ratio, &best);
      if (j < 0) continue;
      disp[x] = refine(s, lo, j, w);
      // The right image's disparity: the cheapest left winner that lands on each right pixel.
      const int xr = x - (lo + j);
      if (xr >= 0 && best < right_cost[static_cast<size_t>(xr)]) {
        right_cost[static_cast<size_t>(xr)] = best;
        right_disp[static_cast<size_t>(xr)] = lo + j;
      }
    }
    if (params.lr_max_diff < 0) continue;
    // A left disparity fails when the right disparities at both pixels it may land on
    // (floor and ceiling of x - d) exist and differ from it by more than lr_max_diff; one
    // that lands left of the right image (the left band) cannot be checked and stays.
    for (int x = 0; x < intervals.cols; ++x) {
      if (disp[x] < 0) continue;
      const int down = disp[x] >> 4, up = (disp[x] + 15) >> 4;
      auto disagrees = [&](int d) {
        const int xr = x - d;
        if (xr < 0 || xr >= intervals.cols) return false;  // no right pixel to check against
        const int r = right_disp[static_cast<size_t>(xr)];
        return r >= 0 && std::abs(r - d) > params.lr_max_diff;
      };
      if (disagrees(down) && disagrees(up)) disp[x] = kInvalid16;
    }
  }
  return out;
}

}  // namespace satloc::stereo
