// The kernels of the coarse-to-fine SGM, written once over the 16-lane type L
// (sgm_lanes.h) and compiled per instruction set: sgm_kernels_base.cpp (the baseline ISA and
// the scalar reference) and sgm_kernels_avx2.cpp (x86-64-v3). Each includer defines
// SATLOC_KERNELS_NS, the namespace of its copy, and SATLOC_KERNELS_LANES, its lane type.
// Everything here has internal linkage but the entry points, so that no inline function
// compiled for AVX2 can stand in for the baseline one at link time.

namespace satloc::stereo::detail::SATLOC_KERNELS_NS {
namespace {

using L = lanes::SATLOC_KERNELS_LANES;

/// L over one pixel's interval (w a multiple of 16) from the previous pixel's costs `prev` (at
/// this pixel's first disparity); writes it to `out`, adds it to `sum`, returns its minimum.
inline int16_t pathStep(const int16_t* prev, const uint8_t* cost, int w, int16_t prev_min, int16_t p1,
                               int16_t p2, int16_t* out, int16_t* sum) {
  const auto penalty = L::splat(p1), jump = L::splat(static_cast<int16_t>(prev_min + p2));
  const auto base = L::splat(prev_min);
  auto least = L::splat(kAbsent);
  for (int j = 0; j < w; j += lanes::kCount) {
    const auto step = L::add(L::min(L::load(prev + j - 1), L::load(prev + j + 1)), penalty);
    const auto best = L::min(L::min(L::load(prev + j), step), jump);
    const auto l = L::sub(L::add(L::widen(cost + j), best), base);
    L::store(out + j, l);
    L::store(sum + j, L::add(L::load(sum + j), l));
    least = L::min(least, l);
  }
  return L::least(least);
}

/// Marks entries [from, from + w) absent again.
inline void clear(int16_t* costs, int from, int w) {
  for (int j = 0; j < w; j += lanes::kCount) L::store(costs + from + j, L::splat(kAbsent));
}

/// A horizontal path (dir +1 left to right, -1 right to left) along one row; `line` and
/// `tmp` are scratch of range + 2 and range entries.
inline void horizontalRowT(const RowView& row, int dir, int16_t p1, int16_t p2, int16_t* line, int16_t* tmp,
                                  int range) {
  std::fill(line + 1, line + 1 + range, int16_t{0});  // the virtual first pixel
  line[0] = line[range + 1] = kAbsent;
  PathCell prev{line, 0, static_cast<int16_t>(range), 0};
  for (int k = 0; k < row.cols; ++k) {
    const int x = dir > 0 ? k : row.cols - 1 - k;
    const int lo = row.lo[x], w = row.width[x];
    const int64_t at = row.start[x];
    const int16_t least = pathStep(line + 1 + lo, row.costs + at, w, prev.least, p1, p2, tmp, row.sums + at);
    clear(line, 1 + prev.lo, prev.width);
    std::memcpy(line + 1 + lo, tmp, sizeof(int16_t) * static_cast<size_t>(w));
    prev = PathCell{line, static_cast<int16_t>(lo), static_cast<int16_t>(w), least};
  }
}

/// One row of a vertical or diagonal path: `above` holds the previous row's cells (the
/// previous pixel of x is at x - dx), `here` receives this row's (stale intervals cleared
/// first); `start` is the virtual first pixel (0 inside, absent at the ends).
inline void verticalRowT(const RowView& row, int dx, int16_t p1, int16_t p2, const PathCell* above,
                                PathCell* here, const int16_t* start) {
  for (int x = 0; x < row.cols; ++x) {
    const int q = x - dx;
    const bool inside = q >= 0 && q < row.cols;
    const int16_t* prev = inside ? above[q].costs : start;
    const int16_t prev_min = inside ? above[q].least : int16_t{0};
    PathCell& cell = here[x];
    clear(cell.costs, 1 + cell.lo, cell.width);
    const int lo = row.lo[x], w = row.width[x];
    const int64_t at = row.start[x];
    cell.least = pathStep(prev + 1 + lo, row.costs + at, w, prev_min, p1, p2, cell.costs + 1 + lo, row.sums + at);
    cell.lo = static_cast<int16_t>(lo);
    cell.width = static_cast<int16_t>(w);
  }
}

/// The winner of one pixel's sums (w a multiple of 16), or -1: not unique, or at an edge of
/// its interval that is not an edge of the range (the minimum may lie outside the interval).
/// `best` gets its sum.
inline int winner(const int16_t* s, int lo, int w, int range, int uniqueness, int* best) {
  auto m = L::load(s);
  for (int k = lanes::kCount; k < w; k += lanes::kCount) m = L::min(m, L::load(s + k));
  const int16_t least = L::least(m);
  int j = 0;
  while (s[j] != least) ++j;
  *best = least;
  if ((j == 0 && lo > 0) || (j == w - 1 && lo + w < range)) return -1;
  if (uniqueness > 0) {
    // The smallest sum beyond +-1 px of the winner must exceed it by the ratio.
    auto other = L::splat(INT16_MAX);
    for (int k = 0; k < w; k += lanes::kCount)
      other = L::min(other, L::maskRange(L::load(s + k), k, j - 1, j + 1, INT16_MAX));
    if (L::least(other) * (100 - uniqueness) < least * 100) return -1;
  }
  return j;
}

}  // namespace

void horizontalRow(const RowView& row, int dir, int16_t p1, int16_t p2, int16_t* line, int16_t* tmp, int range) {
  horizontalRowT(row, dir, p1, p2, line, tmp, range);
}

void verticalRow(const RowView& row, int dx, int16_t p1, int16_t p2, const PathCell* above, PathCell* here,
                 const int16_t* start) {
  verticalRowT(row, dx, p1, p2, above, here, start);
}

int winnerOf(const int16_t* s, int lo, int w, int range, int uniqueness, int* best) {
  return winner(s, lo, w, range, uniqueness, best);
}

/// The costs of one row: pixel x scores disparities lo[x] .. lo[x] + width[x] - 1.
void costRow(const uint32_t* left, const uint32_t* right, int cols, const int16_t* lo, const int16_t* width,
             uint8_t* out) {
  for (int x = 0; x < cols; ++x) {
    const uint32_t c = left[x];
    const int first = x - lo[x], w = width[x];
    if (first - (w - 1) >= 0) {
      const uint32_t* r = right + first;  // disparity lo + j at right[first - j]
      for (int j = 0; j < w; ++j) out[j] = static_cast<uint8_t>(__builtin_popcount(c ^ r[-j]));
    } else {
      for (int j = 0; j < w; ++j) out[j] = static_cast<uint8_t>(__builtin_popcount(c ^ right[std::max(first - j, 0)]));
    }
    out += w;
  }
}

}  // namespace satloc::stereo::detail::SATLOC_KERNELS_NS
