// Path aggregation of the coarse-to-fine SGM over per-pixel intervals
// (satloc/stereo/bounded_sgm.h).
//
// A path keeps the previous pixel's costs in absolute disparities: prev[d + 1] for d in its
// interval and kAbsent elsewhere, with prev[0] and prev[range + 1] always kAbsent, so the
// current pixel reads d - 1, d and d + 1 of the previous one without looking at either
// interval. Entries outside the previous interval are then absent from the minimum, not
// zero. A path starts from a virtual pixel whose costs are all 0, which makes L = C there.
//
// Bounds: L <= C + P2 (the P2 term is always present), so L < 2^14 = kAbsent for the
// validated penalties (p2 <= 4000), kAbsent + P1 fits int16, and so does the sum of 8
// paths (< 8 (24 + 4000) = 32192).
#include <algorithm>
#include <cstring>
#include <string>

#include "satloc/stereo/bounded_sgm.h"
#include "sgm_kernels.h"

namespace satloc::stereo {
namespace {

using detail::kAbsent;
using detail::PathCell;
using detail::RowView;

class Aggregator {
 public:
  Aggregator(const SearchIntervals& s, const SgmPenalties& pen, bool scalar)
      : s_(s), stride_(s.range + 2), p1_(static_cast<int16_t>(pen.p1)), p2_(static_cast<int16_t>(pen.p2)),
        kernels_(detail::sgmKernels(scalar)), start_(static_cast<size_t>(stride_), 0), line_(static_cast<size_t>(stride_)),
        tmp_(static_cast<size_t>(s.range)) {
    start_.front() = start_.back() = kAbsent;
  }

  RowView row(const uint8_t* costs, int16_t* sums, int y) const {
    const size_t p = static_cast<size_t>(y) * s_.cols;
    return {costs, sums, s_.lo.data() + p, s_.width.data() + p, s_.start.data() + p, s_.cols};
  }

  void horizontal(const RowView& row, int dir) {
    kernels_.horizontal_row(row, dir, p1_, p2_, line_.data(), tmp_.data(), s_.range);
  }

  /// The vertical and diagonal paths of `dirs` (dx of each; dy = +1 down or -1 up) over all rows.
  void vertical(const uint8_t* costs, int16_t* sums, int dy, const std::vector<int>& dirs) {
    const size_t cols = static_cast<size_t>(s_.cols), per_row = cols * stride_;
    // Two rows of cells per direction: the previous row and this one. The previous row
    // starts as the virtual first pixels (all 0 over the whole range).
    std::vector<int16_t> store(2 * dirs.size() * per_row, kAbsent);
    std::vector<std::vector<PathCell>> above(dirs.size()), here(dirs.size());
    for (size_t k = 0; k < dirs.size(); ++k) {
      int16_t* a = store.data() + 2 * k * per_row;
      int16_t* b = a + per_row;
      for (size_t x = 0; x < cols; ++x) {
        int16_t* c = a + x * stride_;
        std::fill(c + 1, c + 1 + s_.range, int16_t{0});
        above[k].push_back(PathCell{c, 0, static_cast<int16_t>(s_.range), 0});
        here[k].push_back(PathCell{b + x * stride_, 0, 0, 0});
      }
    }
    for (int i = 0; i < s_.rows; ++i) {
      const RowView r = row(costs, sums, dy > 0 ? i : s_.rows - 1 - i);
      for (size_t k = 0; k < dirs.size(); ++k) {
        kernels_.vertical_row(r, dirs[k], p1_, p2_, above[k].data(), here[k].data(), start_.data());
        std::swap(above[k], here[k]);
      }
    }
  }

 private:
  const SearchIntervals& s_;
  const int stride_;
  const int16_t p1_, p2_;
  const detail::SgmKernels& kernels_;
  std::vector<int16_t> start_;  // the virtual first pixel: 0 inside, absent at the ends
  std::vector<int16_t> line_, tmp_;
};

}  // namespace

void aggregateCosts(const std::vector<uint8_t>& costs, const SearchIntervals& intervals,
                    const SgmPenalties& penalties, std::vector<int16_t>* sums, bool scalar_reference) {
  if (penalties.p1 < 0 || penalties.p2 <= penalties.p1 || penalties.p2 > 4000)
    throw StereoError("stereo: SGM penalties need 0 <= p1 < p2 <= 4000 (p1 " + std::to_string(penalties.p1) +
                      ", p2 " + std::to_string(penalties.p2) + ")");
  if (penalties.paths != 4 && penalties.paths != 8)
    throw StereoError("stereo: SGM paths must be 4 or 8, not " + std::to_string(penalties.paths));
  CV_Assert(static_cast<int64_t>(costs.size()) == intervals.total());
  sums->assign(costs.size(), 0);
  if (intervals.rows == 0 || intervals.cols == 0) return;
  Aggregator agg(intervals, penalties, scalar_reference);
  for (int y = 0; y < intervals.rows; ++y) {
    const RowView r = agg.row(costs.data(), sums->data(), y);
    agg.horizontal(r, +1);
    agg.horizontal(r, -1);
  }
  // The dx of each vertical path (its previous pixel is at x - dx in the row before).
  const std::vector<int> dirs = penalties.paths == 8 ? std::vector<int>{0, 1, -1} : std::vector<int>{0};
  agg.vertical(costs.data(), sums->data(), +1, dirs);
  agg.vertical(costs.data(), sums->data(), -1, dirs);
}

}  // namespace satloc::stereo
