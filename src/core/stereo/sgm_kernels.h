#pragma once
/// @file
/// The inner loops of the coarse-to-fine SGM (satloc/stereo/bounded_sgm.h), compiled once
/// per instruction set (sgm_kernels.inc) and picked at run time from the CPU: AVX2 where the
/// CPU has it, without -march=native for the binary that users install, and the baseline ISA
/// elsewhere; the scalar reference gives the same results bit for bit (integer arithmetic)
/// and is what the tests compare the others with.

#include <cstdint>
#include <vector>

/// 1 where sgm_kernels_avx2.cpp is compiled for x86-64-v3 (GCC on x86-64 Linux).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__linux__)
#define SATLOC_SGM_HAVE_AVX2_COPY 1
#else
#define SATLOC_SGM_HAVE_AVX2_COPY 0
#endif

namespace satloc::stereo::detail {

/// The vertical paths of one pass: path k's previous pixel of x is x - kVerticalShift[k] in
/// the row before; 1 path (the vertical) with 4 paths in all, 3 (and the diagonals) with 8.
constexpr int kVerticalShift[3] = {0, 1, -1};

/// An entry outside a pixel's interval: above any path cost (L <= 24 + P2 < kAbsent for
/// P2 <= 4000), and kAbsent + P1 still fits int16.
constexpr int16_t kAbsent = 0x3FFF;

/// A vertical or diagonal path's state between two rows: each row's costs in a compact
/// buffer of its pixels' intervals, each padded by two kAbsent entries on both sides
/// (cells[0] the previous row's, cells[1] this row's; at least cols (range + 4) entries
/// each), their minima (cols entries each), and an absolute scratch of range + 2 kAbsent.
struct VerticalState {
  int16_t* cells[2];
  int16_t* least[2];
  int16_t* tmp;
};

/// What one row of a level needs.
struct RowView {
  const uint8_t* costs;
  int16_t* sums;
  const int16_t* lo;
  const int16_t* width;
  const int64_t* start;  ///< offsets of this row's pixels in costs and sums
  int cols;
  /// Where the vertical paths store the row's sums: out[start[x] - start[0]] for pixel x (the
  /// row's own part of sums, or a row buffer when the sums are final and nothing reads them
  /// again: the up pass need not write them back to memory).
  int16_t* out;
};

/// One copy of the kernels.
struct SgmKernels {
  const char* name;  ///< "avx2", "baseline" or "scalar"
  /// Both horizontal paths along row `a`, and row `b` too if `two`, added to their sums;
  /// `scratch` holds 4 (range + 2) + 4 range entries.
  void (*horizontal_rows)(const RowView& a, const RowView& b, bool two, int16_t p1, int16_t p2, int16_t* scratch,
                          int range);
  /// One row of the vertical and diagonal paths kVerticalShift[0 .. paths) (paths 1 or 3; the
  /// previous pixel of x at x - shift in the row `above`, or the virtual first pixel `start`, 0 inside
  /// and kAbsent at both ends, where there is none): reads state[k]'s previous row, writes
  /// its current one. Their sum, plus the row's sums unless `write` (the first pass), is
  /// stored to row.out.
  void (*vertical_row)(const RowView& row, const RowView* above, int paths, int16_t p1, int16_t p2,
                       VerticalState* const* state, const int16_t* start, bool write);
  /// The winners of one row's sums (widths multiples of 16; pixel x's at
  /// row_sums[start[x] - start[0]]): index[x] the winner's position in x's interval, or -1 (not
  /// unique, or at an edge of its interval that is not an edge of the range), best[x] its sum,
  /// around[2x] and around[2x + 1] the sums before and after it (its own at an interval's edge).
  void (*winners_row)(const int16_t* row_sums, const int16_t* lo, const int16_t* width, const int64_t* start, int cols,
                      int range, int uniqueness, int16_t* index, int16_t* best, int16_t* around);
  /// The census costs of one row: pixel x scores disparities lo[x] .. lo[x] + width[x] - 1
  /// against the right row given reversed (right_reversed[i] = right[cols - 1 - i]); a match
  /// on a right column before `outside_before` (or before 0) costs `outside_cost`.
  void (*cost_row)(const uint32_t* left, const uint32_t* right_reversed, int cols, const int16_t* lo,
                   const int16_t* width, int outside_before, uint8_t outside_cost, uint8_t* out);
  /// One row of the sparse 9 x 7 census: rows[i] points at the row dy = i - 3 of the image
  /// padded by 4 columns (at its first unpadded column); `planes` is scratch of 3 cols.
  void (*census_row)(const uint8_t* const* rows, int cols, uint8_t* planes, uint32_t* out);
};

/// The fastest copy this CPU runs, or with `scalar_reference` the plain-loop one.
const SgmKernels& sgmKernels(bool scalar_reference = false);
/// Every copy this CPU can run, the scalar reference first (for the tests).
std::vector<const SgmKernels*> sgmKernelCopies();

// The copies (sgm_kernels_*.cpp); each namespace has the four entry points of SgmKernels.
#define SATLOC_SGM_KERNELS_DECLARE(ns)                                                                     \
  namespace ns {                                                                                          \
  void horizontalRows(const RowView&, const RowView&, bool, int16_t, int16_t, int16_t*, int);             \
  void verticalRow(const RowView&, const RowView*, int, int16_t, int16_t, VerticalState* const*,              \
                   const int16_t*, bool);                                                                   \
  void winnersRow(const int16_t*, const int16_t*, const int16_t*, const int64_t*, int, int, int, int16_t*,  \
                  int16_t*, int16_t*);                                                                    \
  void costRow(const uint32_t*, const uint32_t*, int, const int16_t*, const int16_t*, int, uint8_t,     \
               uint8_t*);                                                                                 \
  void censusRow(const uint8_t* const*, int, uint8_t*, uint32_t*);                                       \
  }
SATLOC_SGM_KERNELS_DECLARE(base)
SATLOC_SGM_KERNELS_DECLARE(scalar)
SATLOC_SGM_KERNELS_DECLARE(avx2)
#undef SATLOC_SGM_KERNELS_DECLARE

}  // namespace satloc::stereo::detail
