#pragma once
/// @file
/// Coarse-to-fine semi-global matching with a search interval per pixel (tSGM, Rothermel et
/// al. 2012, "SURE: photogrammetric surface reconstruction from imagery"; the same idea as
/// ELAS's support points). The coarsest pyramid level searches the whole disparity range;
/// each finer level searches, per pixel, an interval around twice the coarser level's
/// disparity, widened where the coarser level is unsure (a depth edge in its neighbourhood,
/// a hole, a pixel its left-right check rejected). A full-resolution pixel then scores about
/// 16 disparities instead of all of them.
///
/// The matching cost is the Hamming distance of a sparse census transform (24 comparisons
/// over a 9 x 7 window), robust to the gain and vignetting differences of the two cameras.
/// Costs and path sums live in flat arrays of the intervals' lengths: a disparity outside a
/// pixel's interval has no cost (it is absent from the path minimum), never a zero one.
///
/// Written here rather than taken from a library: OpenCV's StereoSGBM searches one fixed
/// range for every pixel, and no packaged SGM takes per-pixel bounds.

#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "satloc/stereo/mr_sgbm.h"
#include "satloc/stereo/speckles.h"

namespace satloc::stereo {

/// The search interval [lo, lo + width) of every pixel of an image (row-major), and where its
/// costs start in the flat arrays of matchingCosts() and aggregateCosts(). Widths are
/// multiples of 16 (whole SIMD registers of 16-bit sums) inside [0, range).
struct SearchIntervals {
  int rows = 0, cols = 0;
  int range = 0;                ///< disparities of the level: 0 .. range - 1
  std::vector<int16_t> lo;      ///< first disparity of each pixel's interval
  std::vector<int16_t> width;   ///< its length
  std::vector<int64_t> start;   ///< offset of each pixel's first cost; rows * cols + 1 entries

  /// Every pixel searches the whole range (the coarsest level); range a multiple of 16.
  static SearchIntervals full(int rows, int cols, int range);
  /// The same in place, reusing this object's buffers.
  void setFull(int rows, int cols, int range);
  /// Rows [first, last) alone, with their own offsets from 0.
  SearchIntervals band(int first, int last) const;
  /// Recomputes start from width.
  void index();
  int64_t total() const { return start.empty() ? 0 : start.back(); }
};

/// The intervals of a finer level of `fine_size` from the disparity of the next coarser level
/// (CV_32FC1 in its own pixels, < 0 where invalid, about half the size: cv::pyrDown's). A
/// pixel searches twice the smallest to twice the largest coarse disparity of the 5 x 5
/// coarse neighbourhood, plus `margin` px on each side, in at least `min_width` px (rounded
/// up to 16, centred); with a hole in that neighbourhood, the whole range.
SearchIntervals intervalsFromCoarser(const cv::Mat& coarse, cv::Size fine_size, int range, int min_width,
                                     int margin);
/// The same into `out`, reusing its buffers (no allocation from one pair to the next).
void intervalsFromCoarser(const cv::Mat& coarse, cv::Size fine_size, int range, int min_width, int margin,
                          SearchIntervals* out);

/// Sparse census transform of a grey CV_8UC1 image: CV_32SC1, 24 bits per pixel, set where
/// the neighbour is darker than the centre; the neighbours are every other pixel of the
/// 9 x 7 window (the borders replicated).
cv::Mat censusTransform(const cv::Mat& grey);

/// Cost of every (pixel, disparity) of `intervals`: the Hamming distance (0..24) between the
/// left census at x and the right one at x - d; `outside_cost` where x - d is before column
/// `outside_before` (0: the right image's first column; more for images padded on the left)
/// or before 0: a match that the right image cannot show costs the same at every disparity,
/// so the path terms decide there.
/// Rows [first_row, first_row + intervals.rows) of the census images. `scalar_reference`:
/// the plain-loop kernels (the tests' reference; the same costs).
void matchingCosts(const cv::Mat& census_left, const cv::Mat& census_right, int first_row,
                   const SearchIntervals& intervals, std::vector<uint8_t>* costs, bool scalar_reference = false,
                   int outside_before = 0, int outside_cost = 4);

/// SGM's penalties and paths.
struct SgmPenalties {
  int p1 = 4;      ///< a disparity step of 1 px along a path
  int p2 = 40;     ///< a larger step
  int paths = 8;   ///< 4 (horizontal and vertical) or 8 (and the diagonals)
};

/// The sum over the paths of SGM's path costs L_r(p, d) = C(p, d) + min(L_r(p - r, d),
/// L_r(p - r, d +- 1) + P1, min_k L_r(p - r, k) + P2) - min_k L_r(p - r, k), where an entry
/// outside the previous pixel's interval is absent. Throws StereoError on bad penalties
/// (0 <= p1 < p2 <= 4000: the sums then fit int16). `scalar_reference` runs the plain-loop
/// copy of the kernels instead of the vector one (the tests' reference: the same sums).
void aggregateCosts(const std::vector<uint8_t>& costs, const SearchIntervals& intervals,
                    const SgmPenalties& penalties, std::vector<int16_t>* sums, bool scalar_reference = false);

/// Which disparities the winners of the path sums give.
struct SelectionParams {
  int uniqueness_ratio = 10;  ///< %: the best sum must beat any other beyond +-1 px by this
  int lr_max_diff = 1;        ///< px; < 0 disables the left-right check
};

/// The disparity of each pixel from the path sums: the winner, refined to 1/16 px by a
/// parabola through its neighbours (inside the interval), CV_16SC1 in 1/16 px as StereoSGBM
/// gives it, -16 where the winner is not unique or fails the left-right check (the right
/// image's disparity is the best left winner that lands on each right pixel, as in
/// StereoSGBM). `scalar_reference`: the plain-loop kernels (the same result).
cv::Mat selectDisparities(const std::vector<int16_t>& sums, const SearchIntervals& intervals,
                          const SelectionParams& params, bool scalar_reference = false);

/// The whole coarse-to-fine matcher over the pyramid of MrSgbm (the same region of interest,
/// full-resolution rows, speckle filter and hole filling); MrSgbm runs it for mode kBounded.
class BoundedSgm {
 public:
  /// Throws StereoError on bad parameters.
  explicit BoundedSgm(const StereoParams& params);

  /// Disparity of a grey pair of equal sizes (the rows of the region of interest), in full
  /// resolution pixels, CV_32FC1, kInvalidDisparity where none; with `per_level`, each
  /// level's own disparity before hole filling, too. One compute() at a time per instance.
  cv::Mat compute(const cv::Mat& left, const cv::Mat& right, int fine_rows, std::vector<cv::Mat>* per_level);

  /// The disparity range of each level (px of that level), finest first.
  const std::vector<int>& levelRanges() const { return ranges_; }

 private:
  cv::Mat matchLevel(const cv::Mat& census_left, const cv::Mat& census_right, const SearchIntervals& intervals,
                     int rows, int keep, int out_rows, const SgmPenalties& penalties);

  StereoParams params_;
  SgmPenalties penalties_;
  SelectionParams selection_;
  std::vector<int> ranges_;
  std::vector<SearchIntervals> intervals_;  // one per level, kept from one pair to the next
  SpeckleWorkspace speckles_;
  int threads_ = 1;
  std::vector<std::shared_ptr<struct BandWorkspace>> workspaces_;  // one per band (thread)
};

}  // namespace satloc::stereo
