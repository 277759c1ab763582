// The kernels of the coarse-to-fine SGM, written once over the 16-lane type L
// (sgm_lanes.h) and compiled per instruction set: sgm_kernels_base.cpp (the baseline ISA and
// the scalar reference) and sgm_kernels_avx2.cpp (x86-64-v3). Each includer defines
// SATLOC_KERNELS_NS, the namespace of its copy, and SATLOC_KERNELS_LANES, its lane type.
// Everything here has internal linkage but the entry points, and no standard template is
// instantiated here, so that no inline function compiled for AVX2 can stand in for the
// baseline one at link time.

namespace satloc::stereo::detail::SATLOC_KERNELS_NS {
namespace {

using L = lanes::SATLOC_KERNELS_LANES;

/// One chunk of 16 disparities of L from the previous pixel's costs `prev` (at the chunk's
/// first disparity): C + min(prev(d), prev(d +- 1) + P1, min prev + P2) - min prev.
inline L::V stepChunk(const int16_t* prev, const L::V& cost, const L::V& penalty, const L::V& jump,
                      const L::V& base) {
  const auto step = L::add(L::min(L::load(prev - 1), L::load(prev + 1)), penalty);
  const auto best = L::min(L::min(L::load(prev), step), jump);
  return L::sub(L::add(cost, best), base);
}

/// Marks entries [from, from + w) absent again.
inline void clear(int16_t* costs, int from, int w) {
  for (int j = 0; j < w; j += lanes::kCount) L::store(costs + from + j, L::splat(kAbsent));
}

/// One horizontal path's state along a row: the previous pixel's costs in absolute
/// disparities (`line`, range + 2 entries, kAbsent outside what it holds), interval and
/// minimum. While the intervals stay 16 wide and move by at most 1 px from pixel to pixel
/// (most of the full-resolution level), the previous costs stay in a register (`last`) and
/// their neighbours are lane shifts of it: reading them back from `line` right after they
/// were stored, at other offsets, would wait for the store every pixel (no store-to-load
/// forwarding for such loads), and the path is one chain of dependent pixels.
struct Horizontal {
  int16_t* line;
  int16_t* tmp;  // range entries: a wide interval's new costs before they replace the old
  int lo, width;
  int16_t least;
  L::V last;                // the previous pixel's costs, when its interval is 16 wide
  int line_lo, line_width;  // the entries line holds
  bool in_line;             // whether line holds the previous pixel's costs (else only `last`)

  Horizontal(int16_t* line_buffer, int16_t* tmp_buffer, int range)
      : line(line_buffer), tmp(tmp_buffer), lo(0), width(range), least(0), last(L::splat(0)), line_lo(0),
        line_width(range), in_line(true) {
    for (int i = 1; i <= range; ++i) line[i] = 0;  // the virtual first pixel
    line[0] = line[range + 1] = kAbsent;
  }

  /// Pixel x's costs from the previous pixel's, added to its sums.
  void step(const RowView& row, int x, int16_t p1, int16_t p2) {
    const int new_lo = row.lo[x], w = row.width[x], delta = new_lo - lo;
    const int64_t at = row.start[x];
    const auto penalty = L::splat(p1), jump = L::splat(static_cast<int16_t>(least + p2)), base = L::splat(least);
    if (w == lanes::kCount && width == lanes::kCount && delta >= -1 && delta <= 1) {
      // Lane i of this interval is lane i + delta of the previous one.
      L::V below, same, above;
      if (delta == 0) {
        below = L::shift<-1>(last, kAbsent), same = last, above = L::shift<1>(last, kAbsent);
      } else if (delta == 1) {
        below = last, same = L::shift<1>(last, kAbsent), above = L::shift<2>(last, kAbsent);
      } else {
        below = L::shift<-2>(last, kAbsent), same = L::shift<-1>(last, kAbsent), above = last;
      }
      const auto step = L::add(L::min(below, above), penalty);
      last = L::sub(L::add(L::widen(row.costs + at), L::min(L::min(same, step), jump)), base);
      L::store(row.sums + at, L::add(L::load(row.sums + at), last));
      least = L::least(last);
      in_line = false;
      lo = new_lo;
      return;
    }
    if (!in_line) {  // line still holds an older pixel's costs: the previous ones replace them
      clear(line, 1 + line_lo, line_width);
      L::store(line + 1 + lo, last);
    }
    int16_t* prev = line + 1 + new_lo;
    if (w == lanes::kCount) {
      // One chunk: it reads the previous costs before any is replaced.
      last = stepChunk(prev, L::widen(row.costs + at), penalty, jump, base);
      clear(line, 1 + lo, width);
      L::store(prev, last);
      L::store(row.sums + at, L::add(L::load(row.sums + at), last));
      least = L::least(last);
    } else {
      auto m = L::splat(kAbsent);
      for (int j = 0; j < w; j += lanes::kCount) {
        const auto l = stepChunk(prev + j, L::widen(row.costs + at + j), penalty, jump, base);
        L::store(tmp + j, l);
        L::store(row.sums + at + j, L::add(L::load(row.sums + at + j), l));
        m = L::min(m, l);
      }
      clear(line, 1 + lo, width);
      std::memcpy(prev, tmp, sizeof(int16_t) * static_cast<size_t>(w));
      least = L::least(m);
    }
    lo = line_lo = new_lo;
    width = line_width = w;
    in_line = true;
  }
};

/// Both horizontal paths of row `a`, and of row `b` too if `two`, interleaved (up to four
/// independent chains keep the core busy while each waits on its previous pixel), added to
/// the rows' sums. `scratch` holds 4 (range + 2) + 4 range entries.
inline void horizontalRowsT(const RowView& a, const RowView& b, bool two, int16_t p1, int16_t p2, int16_t* scratch,
                            int range) {
  const size_t line = static_cast<size_t>(range) + 2, tmp = static_cast<size_t>(range);
  int16_t* t = scratch + 4 * line;
  Horizontal ar(scratch, t, range), al(scratch + line, t + tmp, range);
  Horizontal br(scratch + 2 * line, t + 2 * tmp, range), bl(scratch + 3 * line, t + 3 * tmp, range);
  for (int k = 0; k < a.cols; ++k) {
    ar.step(a, k, p1, p2);
    al.step(a, a.cols - 1 - k, p1, p2);
    if (two) {
      br.step(b, k, p1, p2);
      bl.step(b, b.cols - 1 - k, p1, p2);
    }
  }
}

/// One row of the vertical and diagonal paths kVerticalShift[0 .. kPaths) (the previous
/// pixel of x at x - shift in the row before, `above`; none for the first row of a pass:
/// the virtual first pixel `start`). Path k keeps each row's costs in a compact buffer
/// (cells[k][0] the previous row's, cells[k][1] this row's) of the pixels' intervals padded
/// by two absent entries: a pixel whose interval, widened by 1 px on each side, lies inside
/// its previous pixel's widened by 2 reads the previous cell in place (the common case: the
/// entries it reads beyond that cell are its absent padding); any other copies it into the
/// absolute scratch `tmp[k]` (range + 2 entries, absent, and absent again after). The
/// paths' sum (kWrite, the first pass), or it plus the row's sums, is stored to row.out.
/// The path count and the pass are template arguments, and the row's arrays local
/// pointers, so that the per-pixel bookkeeping stays in registers (it is most of the work
/// for 16-wide intervals).
template <int kPaths, bool kWrite>
void verticalRowT(const RowView& row, const RowView* above, int16_t p1, int16_t p2, VerticalState* const* state,
                  const int16_t* start) {
  const uint8_t* __restrict costs = row.costs;
  const int16_t* sums = row.sums;  // may be out itself (the sums written back)
  int16_t* out = row.out;
  const int16_t* __restrict lo_of = row.lo;
  const int16_t* __restrict width_of = row.width;
  const int64_t* __restrict start_of = row.start;
  const int cols = row.cols;
  // Pixel x's cell in a row's compact buffer: its offset from the row's first cost, plus two
  // absent entries on each side of every pixel before it.
  const int64_t row0 = start_of[0];
  const int16_t* above_lo = above ? above->lo : nullptr;
  const int16_t* above_width = above ? above->width : nullptr;
  const int64_t* above_start = above ? above->start : nullptr;
  const int64_t above0 = above ? above_start[0] : 0;
  int16_t* prev_cells[kPaths];
  int16_t* cells[kPaths];
  const int16_t* prev_least[kPaths];
  int16_t* least_out[kPaths];
  int16_t* tmp[kPaths];
  for (int k = 0; k < kPaths; ++k) {
    prev_cells[k] = state[k]->cells[0];
    cells[k] = state[k]->cells[1];
    prev_least[k] = state[k]->least[0];
    least_out[k] = state[k]->least[1];
    tmp[k] = state[k]->tmp;
  }
  const auto penalty = L::splat(p1);
  const auto absent = L::splat(kAbsent);
  for (int x = 0; x < cols; ++x) {
    const int lo = lo_of[x], w = width_of[x];
    const int64_t at = start_of[x];
    const int64_t cell_at = at - row0 + 4 * x + 2;
    const int16_t* prev[kPaths];
    int copied[kPaths];  // the scratch entry a copy started at, or -1
    int copied_width[kPaths];
    L::V jump[kPaths], base[kPaths], least[kPaths];
    for (int k = 0; k < kPaths; ++k) {
      const int q = x - kVerticalShift[k];
      copied[k] = -1;
      copied_width[k] = 0;
      int16_t m = 0;
      if (!above || q < 0 || q >= cols) {
        prev[k] = start + 1 + lo;
      } else {
        const int lq = above_lo[q], wq = above_width[q], delta = lo - lq;
        const int16_t* cell = prev_cells[k] + (above_start[q] - above0 + 4 * q + 2);
        m = prev_least[k][q];
        if (delta >= -1 && delta + w <= wq + 1) {
          prev[k] = cell + delta;
        } else {
          std::memcpy(tmp[k] + 1 + lq, cell, sizeof(int16_t) * static_cast<size_t>(wq));
          copied[k] = lq;
          copied_width[k] = wq;
          prev[k] = tmp[k] + 1 + lo;
        }
      }
      jump[k] = L::splat(static_cast<int16_t>(m + p2));
      base[k] = L::splat(m);
      least[k] = absent;
    }
    for (int j = 0; j < w; j += lanes::kCount) {
      auto total = kWrite ? L::splat(0) : L::load(sums + at + j);
      const auto cost = L::widen(costs + at + j);
      for (int k = 0; k < kPaths; ++k) {
        const auto l = stepChunk(prev[k] + j, cost, penalty, jump[k], base[k]);
        L::store(cells[k] + cell_at + j, l);
        total = L::add(total, l);
        least[k] = L::min(least[k], l);
      }
      L::store(out + (at - row0) + j, total);
    }
    for (int k = 0; k < kPaths; ++k) {
      int16_t* cell = cells[k] + cell_at;
      cell[-2] = cell[-1] = cell[w] = cell[w + 1] = kAbsent;
      least_out[k][x] = L::least(least[k]);
      if (copied[k] >= 0) clear(tmp[k], 1 + copied[k], copied_width[k]);
    }
  }
}

/// The winner of one pixel's sums (w a multiple of 16), or -1: not unique, or at an edge of
/// its interval that is not an edge of the range (the minimum may lie outside the interval).
/// `best` gets its sum.
inline int winner(const int16_t* s, int lo, int w, int range, int uniqueness, int* best) {
  // The first disparity with the least sum, chunk by chunk (a later chunk wins only when
  // strictly less; a data-dependent scalar scan would mispredict).
  int16_t least = 0;
  int j = L::argLeast(L::load(s), &least);
  for (int k = lanes::kCount; k < w; k += lanes::kCount) {
    int16_t m = 0;
    const int i = L::argLeast(L::load(s + k), &m);
    if (m < least) {
      least = m;
      j = k + i;
    }
  }
  *best = least;
  // The smallest sum beyond +-1 px of the winner must exceed it by the ratio. Computed for
  // every pixel and combined without branches: which pixels fail is data, and mispredicted
  // branches cost more than the test.
  auto other = L::splat(INT16_MAX);
  for (int k = 0; k < w; k += lanes::kCount)
    other = L::min(other, L::maskRange(L::load(s + k), k, j - 1, j + 1, INT16_MAX));
  const bool unique = uniqueness <= 0 || L::least(other) * (100 - uniqueness) >= least * 100;
  const bool on_edge = (j == 0 && lo > 0) | (j == w - 1 && lo + w < range);
  return unique & !on_edge ? j : -1;
}

}  // namespace

void horizontalRows(const RowView& a, const RowView& b, bool two, int16_t p1, int16_t p2, int16_t* scratch,
                    int range) {
  horizontalRowsT(a, b, two, p1, p2, scratch, range);
}

void verticalRow(const RowView& row, const RowView* above, int paths, int16_t p1, int16_t p2,
                 VerticalState* const* state, const int16_t* start, bool write) {
  if (paths == 3) {
    if (write) verticalRowT<3, true>(row, above, p1, p2, state, start);
    else verticalRowT<3, false>(row, above, p1, p2, state, start);
  } else {
    if (write) verticalRowT<1, true>(row, above, p1, p2, state, start);
    else verticalRowT<1, false>(row, above, p1, p2, state, start);
  }
}

void winnersRow(const int16_t* row_sums, const int16_t* lo, const int16_t* width, const int64_t* start, int cols,
                int range, int uniqueness, int16_t* index, int16_t* best, int16_t* around) {
  for (int x = 0; x < cols; ++x) {
    int b = 0;
    const int16_t* s = row_sums + (start[x] - start[0]);
    const int w = width[x], j = winner(s, lo[x], w, range, uniqueness, &b);
    index[x] = static_cast<int16_t>(j);
    best[x] = static_cast<int16_t>(b);
    // The neighbours' sums for the sub-pixel parabola; the winner's own at an edge of the
    // interval (a flat parabola: no offset).
    const bool inner = j > 0 && j < w - 1;
    around[2 * x] = inner ? s[j - 1] : static_cast<int16_t>(b);
    around[2 * x + 1] = inner ? s[j + 1] : static_cast<int16_t>(b);
  }
}

/// The costs of one row: pixel x scores disparities lo[x] .. lo[x] + width[x] - 1.
#if defined(SATLOC_KERNELS_AVX2)
namespace {

/// The 16 Hamming distances between `c` and rev[0 .. 16) (AVX2: a nibble table per byte,
/// summed per 32-bit lane), as bytes in the order of rev.
inline void hamming16(uint32_t c, const uint32_t* rev, uint8_t* out) {
  const __m256i table = _mm256_setr_epi8(0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2,
                                         2, 3, 2, 3, 3, 4);
  const __m256i nibble = _mm256_set1_epi8(0x0f), ones8 = _mm256_set1_epi8(1), ones16 = _mm256_set1_epi16(1);
  const __m256i centre = _mm256_set1_epi32(static_cast<int>(c));
  auto count = [&](const uint32_t* p) {
    const __m256i x = _mm256_xor_si256(centre, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)));
    const __m256i low = _mm256_shuffle_epi8(table, _mm256_and_si256(x, nibble));
    const __m256i high = _mm256_shuffle_epi8(table, _mm256_and_si256(_mm256_srli_epi16(x, 4), nibble));
    const __m256i bytes = _mm256_add_epi8(low, high);
    return _mm256_madd_epi16(_mm256_maddubs_epi16(bytes, ones8), ones16);  // per 32-bit lane
  };
  // Packing interleaves the 128-bit halves; the permutes put the lanes back in order.
  const __m256i words = _mm256_permute4x64_epi64(_mm256_packus_epi32(count(rev), count(rev + 8)), 0xD8);
  const __m256i packed = _mm256_permute4x64_epi64(_mm256_packus_epi16(words, words), 0xD8);
  _mm_storeu_si128(reinterpret_cast<__m128i*>(out), _mm256_castsi256_si128(packed));
}

}  // namespace
#endif

void costRow(const uint32_t* left, const uint32_t* right_reversed, int cols, const int16_t* lo, const int16_t* width,
             int outside_before, uint8_t outside_cost, uint8_t* out) {
  // Disparity lo + j of pixel x is the right pixel x - lo - j, at right_reversed[cols - 1 - x + lo + j]:
  // ascending in j.
  for (int x = 0; x < cols; ++x) {
    const uint32_t c = left[x];
    const int first = x - lo[x], w = width[x];
    const uint32_t* r = right_reversed + (cols - 1 - first);
    if (first - (w - 1) >= outside_before) {
#if defined(SATLOC_KERNELS_AVX2)
      for (int j = 0; j < w; j += lanes::kCount) hamming16(c, r + j, out + j);
#else
      for (int j = 0; j < w; ++j) out[j] = static_cast<uint8_t>(__builtin_popcount(c ^ r[j]));
#endif
    } else {  // some matches fall before column outside_before
      for (int j = 0; j < w; ++j)
        out[j] = first - j < outside_before
                     ? outside_cost
                     : static_cast<uint8_t>(__builtin_popcount(c ^ right_reversed[cols - 1 - (first - j)]));
    }
    out += w;
  }
}

void censusRow(const uint8_t* const* rows, int cols, uint8_t* planes, uint32_t* out) {
  // Three planes of 8 bits (one byte per pixel: 32 pixels a register with AVX2), merged at
  // the end. Bit k is neighbour k in the order of censusTransform().
  uint8_t* plane[3] = {planes, planes + cols, planes + 2 * cols};
  std::memset(planes, 0, 3 * static_cast<size_t>(cols));
  const uint8_t* centre = rows[3];
  int bit = 0;
  for (int dy = -3; dy <= 3; ++dy) {
    if (dy % 2 == 0 && dy != 0) continue;
    for (int dx = -4; dx <= 4; dx += 2, ++bit) {
      if (dy == 0 && dx == 0) {
        --bit;
        continue;
      }
      const uint8_t* n = rows[dy + 3] + dx;
      uint8_t* p = plane[bit / 8];
      const auto mask = static_cast<uint8_t>(1u << (bit % 8));
      for (int x = 0; x < cols; ++x) p[x] = static_cast<uint8_t>(p[x] | (n[x] < centre[x] ? mask : 0));
    }
  }
  for (int x = 0; x < cols; ++x)
    out[x] = uint32_t{plane[0][x]} | uint32_t{plane[1][x]} << 8 | uint32_t{plane[2][x]} << 16;
}

}  // namespace satloc::stereo::detail::SATLOC_KERNELS_NS
