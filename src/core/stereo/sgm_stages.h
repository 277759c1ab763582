#pragma once
/// @file
/// The aggregation and selection stages of the coarse-to-fine SGM with buffers kept from one
/// pair to the next (no allocation nor page faults per frame), and the winners of each row
/// taken as soon as its sums are final, while they are still in the cache. The public
/// aggregateCosts() and selectDisparities() (satloc/stereo/bounded_sgm.h) run these.

#include <cstdint>
#include <functional>
#include <vector>

#include <opencv2/core.hpp>

#include "satloc/stereo/bounded_sgm.h"
#include "sgm_kernels.h"

namespace satloc::stereo::detail {

/// SGM's path sums over per-pixel intervals in two passes: down (the vertical paths from
/// above, which write the sums, and both horizontal paths of each row) and up (the vertical
/// paths from below, added).
class Aggregation {
 public:
  /// The sums of `costs`. With `row_done`, row_done(y, row_sums) is called when row y's are
  /// final (the rows in the order of the up pass), and only row_sums holds them (pixel x's at
  /// row_sums[start - the row's first start]; valid during the call): *sums then keeps the
  /// down pass's, which saves writing them back to memory. Only the rows `wanted` (all if
  /// empty) get their sums and row_done; the others are only matched for the vertical paths
  /// to settle before them (the rows above, the down pass; below, the up pass), and their
  /// sums are left undefined. Throws StereoError on bad penalties.
  void run(const std::vector<uint8_t>& costs, const SearchIntervals& intervals, const SgmPenalties& penalties,
           bool scalar_reference, std::vector<int16_t>* sums,
           const std::function<void(int, const int16_t*)>& row_done = {}, cv::Range wanted = cv::Range());

 private:
  void pass(const std::vector<uint8_t>& costs, const SearchIntervals& s, int vertical_paths, bool down,
            cv::Range wanted, const std::function<void(int, const int16_t*)>& row_done);

  std::vector<int16_t> cells_, scratch_, start_, row_sums_;
  const SgmKernels* kernels_ = nullptr;
  std::vector<int16_t>* sums_ = nullptr;
  int16_t p1_ = 0, p2_ = 0;
};

/// The winners of each row of the sums: sub-pixel, uniqueness and the left-right check.
class Selection {
 public:
  Selection(const SelectionParams& params, bool scalar_reference)
      : params_(params), kernels_(sgmKernels(scalar_reference)) {}
  /// Row y's disparities (CV_16S, 1/16 px, -16 invalid) into `out`, of intervals.cols, from
  /// its sums (pixel x's at row_sums[start - the row's first start]).
  void row(const int16_t* row_sums, const SearchIntervals& intervals, int y, int16_t* out);

 private:
  SelectionParams params_;
  const SgmKernels& kernels_;
  std::vector<int> right_cost_, right_disp_;
  std::vector<int16_t> index_, best_, around_, offset_;
};

/// Checks SGM penalties; throws StereoError naming the bad one.
void checkPenalties(const SgmPenalties& penalties);

}  // namespace satloc::stereo::detail
