// Path aggregation of the coarse-to-fine SGM over per-pixel intervals
// (satloc/stereo/bounded_sgm.h).
//
// The horizontal paths keep the previous pixel's costs in absolute disparities (d at d + 1,
// kAbsent outside its interval and at both ends), the vertical and diagonal ones each row's
// costs in compact cells padded by kAbsent (sgm_kernels.h, VerticalState): either way an
// entry outside the previous pixel's interval is absent from the minimum, not zero. A path
// starts from a virtual pixel whose costs are all 0, which makes L = C there.
//
// Bounds: L <= C + P2 (the P2 term is always present), so L < 2^14 = kAbsent for the
// validated penalties (p2 <= 4000), kAbsent + P1 fits int16, and so does the sum of 8
// paths (< 8 (24 + 4000) = 32192).
#include <algorithm>
#include <string>

#include "satloc/stereo/bounded_sgm.h"
#include "sgm_stages.h"

namespace satloc::stereo {
namespace detail {

void checkPenalties(const SgmPenalties& penalties) {
  if (penalties.p1 < 0 || penalties.p2 <= penalties.p1 || penalties.p2 > 4000)
    throw StereoError("stereo: SGM penalties need 0 <= p1 < p2 <= 4000 (p1 " + std::to_string(penalties.p1) +
                      ", p2 " + std::to_string(penalties.p2) + ")");
  if (penalties.paths != 4 && penalties.paths != 8)
    throw StereoError("stereo: SGM paths must be 4 or 8, not " + std::to_string(penalties.paths));
}

void Aggregation::run(const std::vector<uint8_t>& costs, const SearchIntervals& intervals,
                      const SgmPenalties& penalties, bool scalar_reference, std::vector<int16_t>* sums,
                      const std::function<void(int, const int16_t*)>& row_done, cv::Range wanted) {
  checkPenalties(penalties);
  CV_Assert(static_cast<int64_t>(costs.size()) == intervals.total());
  kernels_ = &sgmKernels(scalar_reference);
  p1_ = static_cast<int16_t>(penalties.p1);
  p2_ = static_cast<int16_t>(penalties.p2);
  sums_ = sums;
  sums->resize(costs.size());  // every entry is written by the down pass before it is read
  if (intervals.rows == 0 || intervals.cols == 0) return;
  const size_t stride = static_cast<size_t>(intervals.range) + 2;
  scratch_.resize(8 * stride);
  start_.assign(stride, 0);  // the virtual first pixel: 0 inside, absent at the ends
  start_.front() = start_.back() = kAbsent;
  // The vertical paths of each pass (sgm_kernels.h, kVerticalShift): 4 paths, the vertical
  // one (and the horizontal ones); 8, and the diagonals. (Only the paths from above and the
  // horizontal ones, 5 in one pass, were clearly worse than 8 on Middlebury Aloe.)
  const int paths = penalties.paths == 4 ? 1 : 3;
  if (wanted.empty()) wanted = cv::Range(0, intervals.rows);
  CV_Assert(wanted.start >= 0 && wanted.end <= intervals.rows);
  pass(costs, intervals, paths, true, wanted, {});
  pass(costs, intervals, paths, false, wanted, row_done);
}

void Aggregation::pass(const std::vector<uint8_t>& costs, const SearchIntervals& s, int vertical_paths,
                       bool down, cv::Range wanted, const std::function<void(int, const int16_t*)>& row_done) {
  const size_t cols = static_cast<size_t>(s.cols), stride = static_cast<size_t>(s.range) + 2;
  const size_t cell_row = cols * (static_cast<size_t>(s.range) + 4) + 4;
  const size_t paths = static_cast<size_t>(vertical_paths);
  // Per path: two rows of compact cells, two rows of minima, one absolute scratch.
  cells_.resize(paths * (2 * cell_row + 2 * cols + stride));
  VerticalState states[3];
  VerticalState* state[3];
  for (size_t k = 0; k < paths; ++k) {
    int16_t* base = cells_.data() + k * (2 * cell_row + 2 * cols + stride);
    states[k] = VerticalState{{base, base + cell_row}, {base + 2 * cell_row, base + 2 * cell_row + cols},
                              base + 2 * cell_row + 2 * cols};
    std::fill(states[k].tmp, states[k].tmp + stride, kAbsent);
    state[k] = &states[k];
  }
  // The up pass with row_done stores each row's final sums to a row buffer, not back.
  const bool to_buffer = !down && row_done;
  auto view = [&](int y) {
    const size_t p = static_cast<size_t>(y) * cols;
    const int64_t first = s.start[p];
    if (to_buffer) row_sums_.resize(std::max<size_t>(row_sums_.size(), static_cast<size_t>(s.start[p + cols] - first)));
    int16_t* out = to_buffer ? row_sums_.data() : sums_->data() + first;
    return RowView{costs.data(), sums_->data(), s.lo.data() + p, s.width.data() + p, s.start.data() + p, s.cols, out};
  };
  RowView previous{};
  int pending = -1;  // a row of the down pass whose horizontal paths wait for the next one
  // The down pass ends with the last wanted row, the up pass with the first; the rows below
  // the wanted ones have no sums of the down pass (the up pass writes, not adds, there).
  const int passes = down ? wanted.end : s.rows - wanted.start;
  for (int i = 0; i < passes; ++i) {
    const int y = down ? i : s.rows - 1 - i;
    const bool is_wanted = y >= wanted.start && y < wanted.end;
    const RowView row = view(y);
    kernels_->vertical_row(row, i > 0 ? &previous : nullptr, vertical_paths, p1_, p2_, state,
                           start_.data(), down || y >= wanted.end);
    for (size_t k = 0; k < paths; ++k) {
      std::swap(states[k].cells[0], states[k].cells[1]);
      std::swap(states[k].least[0], states[k].least[1]);
    }
    previous = row;
    if (!is_wanted) continue;
    if (!down) {
      if (row_done) row_done(y, row.out);  // the up pass is the last: the row's sums are final
      continue;
    }
    // Two rows' horizontal paths at once: four independent chains.
    if (pending < 0 && i + 1 < passes) {
      pending = y;
      continue;
    }
    kernels_->horizontal_rows(row, pending >= 0 ? view(pending) : row, pending >= 0, p1_, p2_, scratch_.data(),
                              s.range);
    pending = -1;
  }
}

}  // namespace detail

void aggregateCosts(const std::vector<uint8_t>& costs, const SearchIntervals& intervals,
                    const SgmPenalties& penalties, std::vector<int16_t>* sums, bool scalar_reference) {
  detail::Aggregation().run(costs, intervals, penalties, scalar_reference, sums);
}

}  // namespace satloc::stereo
