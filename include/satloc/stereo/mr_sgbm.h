#pragma once
/// @file
/// Multi-resolution semi-global block matching (MR-SGBM, Senlet & Elgammal 2011, DESIGN §6):
/// OpenCV's StereoSGBM runs on a 4-level image pyramid of the rectified pair, and the holes of
/// each finer level are filled with the scaled disparity of the coarser one.

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "satloc/stereo/speckles.h"

namespace satloc::stereo {

/// Marks a pixel without a disparity in every disparity image of this module. The minimum
/// disparity is always 0, so any negative value is invalid; -1 is what StereoSGBM gives too.
constexpr float kInvalidDisparity = -1.0f;

/// A bad stereo input or parameter; what() names it.
class StereoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The matcher of each level: the cost aggregation of cv::StereoSGBM, or satloc's own
/// coarse-to-fine SGM with a search interval per pixel (satloc/stereo/bounded_sgm.h).
enum class SgbmMode {
  kSgbm,      ///< 5 directions, single-threaded inside OpenCV
  kThreeWay,  ///< SGBM_3WAY: 3-way aggregation, fast and multi-threaded (default)
  kHh4,       ///< HH4: 4 directions, full-image passes
  kBounded,   ///< "tsgm": census costs, 4 or 8 paths, per-pixel intervals from the coarser level
};

/// Parses "sgbm", "3way", "hh4" or "tsgm" (case-sensitive); throws StereoError naming the value.
SgbmMode sgbmModeFromString(const std::string& name);

/// Parameters of (MR-)SGBM. The defaults are the node's defaults (config/stereo_depth.yaml).
struct StereoParams {
  /// Pyramid levels: 1 is plain single-level SGBM, 4 is the paper's MR-SGBM. Levels whose
  /// image would be too small for the block and disparity range are skipped.
  int levels = 4;
  /// Disparity search range at full resolution (px); rounded up to a multiple of 16.
  /// Each coarser level searches num_disparities / 2^k (at least 16).
  int num_disparities = 64;
  /// Range the full-resolution level itself searches (px, rounded up to a multiple of 16;
  /// 0 = num_disparities) when there are coarser levels: they cover num_disparities at a
  /// fraction of the cost, and level 0 refines the range the road needs. With the
  /// BumbleBee2 1.7 m up, the nearest ground the image sees (its bottom row) is 3.6 m ahead,
  /// at 27 px, so 32 px cover the road; the closer obstacles come from the coarser levels.
  /// Single-level SGBM (levels = 1) always searches num_disparities.
  int fine_disparities = 32;
  int block_size = 5;          ///< matching block side (px, odd, 1..11)
  int p1 = 0;                  ///< SGM small-jump penalty; 0 = 8 * block_size^2
  int p2 = 0;                  ///< SGM large-jump penalty; 0 = 32 * block_size^2
  SgbmMode mode = SgbmMode::kThreeWay;
  int uniqueness_ratio = 10;   ///< best cost must beat the second best by this (%)
  int pre_filter_cap = 31;     ///< clip of the x-derivative prefilter (grey levels)
  /// Left-right consistency: max difference (px) between the left disparity and the right
  /// one that StereoSGBM derives from the same cost volume (disp12MaxDiff); < 0 disables it.
  int lr_max_diff = 1;
  /// Speckle filter: blobs of fewer pixels than this (counted at full resolution; scaled
  /// by 1/4 per level) are removed; 0 disables it.
  int speckle_window = 100;
  double speckle_range = 2.0;  ///< max disparity step (px) inside one speckle blob
  /// Gives disparities to the left band of width num_disparities, whose matches lie left of
  /// the right image: the SGBM modes pad both images on the left by the disparity range
  /// (SGBM never matches the band), tsgm costs those matches a flat P1 (BoundedSgm).
  bool fill_left_border = true;
  /// Hole filling: a coarse disparity fills a hole only if it is at most this much (px of the
  /// finer level) above the smaller of the nearest valid disparities left and right of it in
  /// its row; < 0 fills every hole. Holes beside a depth edge are mostly occlusions, whose
  /// true disparity is the background's (the smaller), while coarse SGBM fattens the
  /// foreground into them; holes in weak texture (a road) lie between similar disparities.
  double fill_max_excess = 1.0;
  /// Region of interest: rows [roi_top_fraction, roi_bottom_fraction) * height are matched,
  /// the rest stays invalid. 0.45 keeps everything from 0.05 of the height above the horizon
  /// of a level camera (horizon = cy, about half the height) down: the road, also uphill
  /// (for the BumbleBee2 2.7 deg above level: a 9 % climb at 40 m), and the obstacles on it.
  double roi_top_fraction = 0.45;
  double roi_bottom_fraction = 1.0;
  /// Lower edge of the full-resolution level's rows (fraction of the height, in
  /// (roi_top_fraction, roi_bottom_fraction]) when there are coarser levels: below it the
  /// half-resolution level gives the disparities. There the ground is near and sampled far
  /// more densely than the top view or the map use: for the BumbleBee2 1.7 m up, the rows
  /// below 0.87 of the height see the road nearer than 4.9 m (d > 20 px), where a full
  /// resolution pixel is 6 mm wide. Single-level SGBM always matches the whole region.
  double fine_bottom_fraction = 0.87;

  /// Threads of one compute(): 0 = OpenCV's (cv::getNumThreads()), 1 = every level on the
  /// calling thread. In a pipeline that already keeps the cores busy with other stages, 1
  /// spends the least CPU per pair (no idle waiting at the end of an unevenly split loop).
  int threads = 0;

  // Mode kBounded ("tsgm") only. It matches census costs (a fixed 9 x 7 window: block_size
  // and pre_filter_cap do not apply), its automatic p1 and p2 are in census bits (4 and 40),
  // and every level searches num_disparities / 2^k, bounded per pixel (fine_disparities
  // does not apply).
  /// The least search interval of a pixel of a finer level (px, rounded up to 16): twice
  /// the coarser disparity +- search_margin, widened to this.
  int search_width = 16;
  /// Px added on each side of twice the coarser neighbourhood's disparities.
  int search_margin = 2;
  /// Aggregation paths of the coarser levels: 4 (horizontal, vertical) or 8 (and the
  /// diagonals). They set the intervals, where a wrong disparity costs most.
  int sgm_paths = 8;
  /// Paths of the full-resolution level (with coarser levels): its intervals are already
  /// narrow, so 4 cost half of 8 and lose little.
  int fine_sgm_paths = 4;

  /// Throws StereoError naming the first bad field.
  void validate() const;
};

/// MR-SGBM disparity of a rectified pair. The pair is matched in grey (colour is converted),
/// so the automatic P1/P2 are those of one channel. The pyramid levels, and row stripes of
/// the full-resolution level (one per thread: `threads`, or cv::getNumThreads() at
/// construction when it is 0), are the independent tasks of one cv::parallel_for_, so with
/// threads 0 results can differ slightly, near stripe borders, between machines with
/// different core counts; threads 1 matches everything on the calling thread and gives the
/// same result everywhere. Holds one cv::StereoSGBM per task, so one instance must not run
/// compute() from two threads at once.
class MrSgbm {
 public:
  /// Throws StereoError on bad parameters.
  explicit MrSgbm(const StereoParams& params);

  /// Disparity of `left` (CV_8UC1 or BGR CV_8UC3) against `right` (same size and type),
  /// in full-resolution pixels: CV_32FC1 of the left image's size, kInvalidDisparity where
  /// no level has a valid match or outside the region of interest. Throws StereoError on
  /// empty, mismatched or unsupported images.
  cv::Mat compute(const cv::Mat& left, const cv::Mat& right);

  /// Like compute(), and also returns each level's own disparity (in that level's pixels,
  /// before hole filling, region of interest only) for inspection and benchmarks.
  cv::Mat compute(const cv::Mat& left, const cv::Mat& right, std::vector<cv::Mat>* per_level);

  /// The rows [first, last) that compute() matches for an image of `height` rows.
  cv::Range roiRows(int height) const;
  /// Rows of the full-resolution level's matching, relative to the first row of roiRows().
  int fineRows(int height) const;

  /// The largest disparity compute() returns (px): num_disparities rounded up to a multiple
  /// of 16, minus 1. Scaled coarse values beyond it are dropped.
  int maxDisparity() const { return max_disparity_; }

  /// The disparity range each pyramid level searches, in that level's pixels.
  const std::vector<int>& levelDisparities() const { return level_disparities_; }

  const StereoParams& params() const { return params_; }

 private:
  /// One SGBM run: rows of one pyramid level (a stripe of level 0, or a whole coarser one).
  struct Task {
    int level;
    int matcher;             // index into matchers_[level]
    cv::Range output_rows;   // rows of the level written by this task
    cv::Range input_rows;    // rows matched: the output rows and their overlap
  };
  std::vector<Task> planTasks(const std::vector<cv::Mat>& pyr_left, int fine_rows) const;
  /// The full image's disparity from the region of interest's (rows), clipped to maxDisparity().
  cv::Mat inImage(const cv::Mat& roi_disparity, cv::Size size, cv::Range rows) const;
  void matchTask(const Task& task, const std::vector<cv::Mat>& pyr_left,
                 const std::vector<cv::Mat>& pyr_right, std::vector<cv::Mat>& disp16);

  StereoParams params_;
  int stripes_ = 1;                                                // level-0 stripes
  std::vector<std::vector<cv::Ptr<cv::StereoMatcher>>> matchers_;  // [level][stripe]
  std::vector<int> level_disparities_;
  int max_disparity_ = 0;
  std::shared_ptr<class BoundedSgm> bounded_;  // mode kBounded
  SpeckleWorkspace speckles_;
};

/// Fills the invalid pixels of `fine` (CV_32FC1) with 2 x the nearest-neighbour upsampled
/// disparity of `coarse` (CV_32FC1, about half of fine's size: cv::pyrDown's). Pixels that
/// are valid in `fine`, or invalid in `coarse`, are kept. With max_excess >= 0 (px of the
/// fine level), a hole takes the coarse value only if it exceeds the smaller of the nearest
/// valid fine disparities left and right in its row by at most max_excess (see
/// StereoParams::fill_max_excess); a hole with no valid neighbour in its row is always filled.
void fillHolesFromCoarser(cv::Mat& fine, const cv::Mat& coarse, double max_excess = -1.0);

/// Share (0..1) of valid disparities (>= 0) among the pixels of `mask` (CV_8UC1, non-zero
/// = counted), or among all pixels if the mask is empty.
double disparityDensity(const cv::Mat& disparity, const cv::Mat& mask = cv::Mat());

}  // namespace satloc::stereo
