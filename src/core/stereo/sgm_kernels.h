#pragma once
/// @file
/// The inner loops of the coarse-to-fine SGM (satloc/stereo/bounded_sgm.h), compiled once
/// per instruction set (sgm_kernels.inc) and picked at run time from the CPU: AVX2 where the
/// CPU has it, without -march=native for the binary that users install, and the baseline ISA
/// elsewhere; the scalar reference gives the same results bit for bit (integer arithmetic)
/// and is what the tests compare the others with.

#include <cstdint>

/// 1 where sgm_kernels_avx2.cpp is compiled for x86-64-v3 (GCC on x86-64 Linux).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__linux__)
#define SATLOC_SGM_HAVE_AVX2_COPY 1
#else
#define SATLOC_SGM_HAVE_AVX2_COPY 0
#endif

namespace satloc::stereo::detail {

/// An entry outside a pixel's interval: above any path cost (L <= 24 + P2 < kAbsent for
/// P2 <= 4000), and kAbsent + P1 still fits int16.
constexpr int16_t kAbsent = 0x3FFF;

/// The previous pixel of a path: its costs in absolute disparities (range + 2 entries,
/// disparity d at d + 1, kAbsent outside its interval), its interval and minimum.
struct PathCell {
  int16_t* costs;
  int16_t lo, width, least;
};

/// What one row of a level needs.
struct RowView {
  const uint8_t* costs;
  int16_t* sums;
  const int16_t* lo;
  const int16_t* width;
  const int64_t* start;  ///< offsets of this row's pixels in costs and sums
  int cols;
};

/// One copy of the kernels.
struct SgmKernels {
  const char* name;  ///< "avx2", "baseline" or "scalar"
  /// A horizontal path (dir +1 left to right, -1 right to left) along one row, added to its
  /// sums; `line` and `tmp` are scratch of range + 2 and range entries.
  void (*horizontal_row)(const RowView& row, int dir, int16_t p1, int16_t p2, int16_t* line, int16_t* tmp,
                         int range);
  /// One row of a vertical or diagonal path: `above` holds the previous row's cells (the
  /// previous pixel of x at x - dx), `here` gets this row's (their stale intervals cleared
  /// first); `start` is the virtual first pixel (0 inside, kAbsent at both ends).
  void (*vertical_row)(const RowView& row, int dx, int16_t p1, int16_t p2, const PathCell* above, PathCell* here,
                       const int16_t* start);
  /// The winner of one pixel's sums (w a multiple of 16), or -1: not unique, or at an edge
  /// of its interval that is not an edge of the range. `best` gets its sum.
  int (*winner)(const int16_t* sums, int lo, int w, int range, int uniqueness, int* best);
  /// The census costs of one row: pixel x scores disparities lo[x] .. lo[x] + width[x] - 1.
  void (*cost_row)(const uint32_t* left, const uint32_t* right, int cols, const int16_t* lo, const int16_t* width,
                   uint8_t* out);
};

/// The fastest copy this CPU runs, or with `scalar_reference` the plain-loop one.
const SgmKernels& sgmKernels(bool scalar_reference = false);

// The copies (sgm_kernels_*.cpp); each namespace has the four entry points of SgmKernels.
#define SATLOC_SGM_KERNELS_DECLARE(ns)                                                                     \
  namespace ns {                                                                                          \
  void horizontalRow(const RowView&, int, int16_t, int16_t, int16_t*, int16_t*, int);                    \
  void verticalRow(const RowView&, int, int16_t, int16_t, const PathCell*, PathCell*, const int16_t*);  \
  int winnerOf(const int16_t*, int, int, int, int, int*);                                                 \
  void costRow(const uint32_t*, const uint32_t*, int, const int16_t*, const int16_t*, uint8_t*);         \
  }
SATLOC_SGM_KERNELS_DECLARE(base)
SATLOC_SGM_KERNELS_DECLARE(scalar)
SATLOC_SGM_KERNELS_DECLARE(avx2)
#undef SATLOC_SGM_KERNELS_DECLARE

}  // namespace satloc::stereo::detail
