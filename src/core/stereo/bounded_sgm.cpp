// The coarse-to-fine SGM over MrSgbm's pyramid (satloc/stereo/bounded_sgm.h).
#include "satloc/stereo/bounded_sgm.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "sgm_stages.h"

namespace satloc::stereo {

/// The buffers of one band of a level, kept from one pair to the next.
struct BandWorkspace {
  std::vector<uint8_t> costs;
  std::vector<int16_t> sums;
  detail::Aggregation aggregation;
};

namespace {

int roundUp16(int n) { return std::max(16, (n + 15) / 16 * 16); }

// Penalties for the census costs (0..24 bits) when p1 and p2 are 0: about a sixth and 1.7
// times of the cost of a wrong match in texture (10-14 bits); libSGM's 10 and 120 for its
// 63-bit census scaled to 24 bits are close.
constexpr int kAutoP1 = 4, kAutoP2 = 40;
// Rows a band of a level is matched beyond the rows it keeps, so that the vertical paths
// have settled at its edges.
constexpr int kBandOverlap = 32;

/// Speckle filter (cv::filterSpeckles' result) and conversion of a level's CV_16S disparity
/// to px (kInvalidDisparity).
cv::Mat toPixels(cv::Mat disp16, int window, double range, SpeckleWorkspace* speckles) {
  removeSpeckles(disp16, -16, window, cvRound(range * 16.0), speckles);
  cv::Mat out(disp16.size(), CV_32FC1);
  for (int y = 0; y < disp16.rows; ++y) {
    const int16_t* d = disp16.ptr<int16_t>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < disp16.cols; ++x) o[x] = d[x] < 0 ? kInvalidDisparity : static_cast<float>(d[x]) / 16.0f;
  }
  return out;
}

/// Marks invalid every disparity (CV_16S, 1/16 px) whose match lies left of the image.
void invalidateLeftBand(cv::Mat* disp16) {
  for (int y = 0; y < disp16->rows; ++y) {
    auto* d = disp16->ptr<int16_t>(y);
    for (int x = 0; x < disp16->cols; ++x)
      if (d[x] >= 0 && 16 * x < d[x]) d[x] = -16;
  }
}

}  // namespace

BoundedSgm::BoundedSgm(const StereoParams& params) : params_(params) {
  params_.validate();
  penalties_.p1 = params_.p1 > 0 ? params_.p1 : kAutoP1;
  penalties_.p2 = params_.p2 > 0 ? params_.p2 : std::max(kAutoP2, penalties_.p1 + 1);
  penalties_.paths = params_.sgm_paths;
  selection_ = {params_.uniqueness_ratio, params_.lr_max_diff};
  threads_ = params_.threads > 0 ? params_.threads : std::max(1, cv::getNumThreads());
  for (int k = 0; k < params_.levels; ++k)
    ranges_.push_back(roundUp16(static_cast<int>(std::ceil(params_.num_disparities / std::pow(2.0, k)))));
  detail::checkPenalties(penalties_);  // here, not at the first pair
  detail::checkPenalties({penalties_.p1, penalties_.p2, params_.fine_sgm_paths});
  intervals_.resize(ranges_.size());
  for (int b = 0; b < threads_; ++b) workspaces_.push_back(std::make_shared<BandWorkspace>());
}

cv::Mat BoundedSgm::matchLevel(const cv::Mat& census_left, const cv::Mat& census_right,
                               const SearchIntervals& intervals, int rows, int keep, int out_rows,
                               const SgmPenalties& penalties) {
  // Rows [0, keep) are wanted; those below, to `rows`, only let the vertical paths settle;
  // the disparity has out_rows, invalid from keep on.
  cv::Mat disp16(out_rows, intervals.cols, CV_16SC1);
  disp16.rowRange(keep, out_rows).setTo(-16);
  const int bands = keep >= 4 * kBandOverlap * threads_ ? threads_ : 1;
  auto band = [&](int b) {
    const int keep0 = keep * b / bands, keep1 = keep * (b + 1) / bands;
    const int in0 = std::max(0, keep0 - kBandOverlap), in1 = std::min(rows, keep1 + kBandOverlap);
    BandWorkspace& ws = *workspaces_[static_cast<size_t>(b)];
    // One band is the whole level: no copy of its intervals.
    SearchIntervals copy;
    if (bands > 1) copy = intervals.band(in0, in1);
    const SearchIntervals& s = bands > 1 ? copy : intervals;
    // A match left of the right image (the left band's) costs P1 at every disparity: less
    // than a real mismatch, and the same for all, so that the paths carry the band's
    // disparity in from its neighbours (the census costs of a replicated border there are
    // structured junk that left many of the band's road pixels without a unique winner; the
    // figures are in issue 27's note).
    matchingCosts(census_left, census_right, in0, s, &ws.costs, false, 0, std::min(penalties.p1, 24));
    // Each kept row's winners as soon as its sums are final.
    detail::Selection selection(selection_, false);
    ws.aggregation.run(
        ws.costs, s, penalties, false, &ws.sums,
        [&](int y, const int16_t* row_sums) { selection.row(row_sums, s, y, disp16.ptr<int16_t>(in0 + y)); },
        cv::Range(keep0 - in0, keep1 - in0));
  };
  if (bands == 1) {
    band(0);
  } else {
    cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& r) {
      for (int b = r.start; b < r.end; ++b) band(b);
    }, bands);
  }
  return disp16;
}

cv::Mat BoundedSgm::compute(const cv::Mat& left, const cv::Mat& right, int fine_rows,
                            std::vector<cv::Mat>* per_level) {
  CV_Assert(left.type() == CV_8UC1 && right.type() == CV_8UC1 && left.size() == right.size());
  std::vector<cv::Mat> pyr_left{left}, pyr_right{right};
  for (int k = 1; k < params_.levels; ++k) {
    cv::Mat l, r;
    cv::pyrDown(pyr_left.back(), l);
    cv::pyrDown(pyr_right.back(), r);
    // A level narrower than its range plus the census window, or lower than the window,
    // would carry almost no matches; it and the coarser ones are skipped.
    if (l.cols < ranges_[static_cast<size_t>(k)] + 9 || l.rows < 7) break;
    pyr_left.push_back(l);
    pyr_right.push_back(r);
  }
  const int n = static_cast<int>(pyr_left.size());
  if (per_level) per_level->assign(static_cast<size_t>(n), cv::Mat());
  // The level below in resolution: its own disparity (holes where it found none or its
  // left-right check failed: the finer level searches the whole range there) and the
  // filled one (that fills the finer level's holes).
  cv::Mat coarser_own, coarser;
  for (int k = n - 1; k >= 0; --k) {
    const cv::Mat& l = pyr_left[static_cast<size_t>(k)];
    const int range = ranges_[static_cast<size_t>(k)];
    // With coarser levels, full resolution matches its own rows (and an overlap below them).
    const int rows = k == 0 && n > 1 ? std::min(l.rows, fine_rows + kBandOverlap) : l.rows;
    const cv::Mat& r = pyr_right[static_cast<size_t>(k)];
    // The left band, whose matches lie left of the right image, gets a flat cost there
    // (matchLevel) and keeps what the paths carry in with fill_left_border (MR-SGBM's
    // option; it pads both images instead, which for this matcher only added columns of
    // flat costs that searched the whole range: the replicated guide is full of holes), or
    // is left invalid.
    SearchIntervals& intervals = intervals_[static_cast<size_t>(k)];
    if (coarser.empty())
      intervals.setFull(rows, l.cols, range);
    else
      intervalsFromCoarser(coarser_own, cv::Size(l.cols, rows), range, params_.search_width, params_.search_margin,
                           &intervals);
    SgmPenalties penalties = penalties_;
    if (k == 0 && n > 1) penalties.paths = params_.fine_sgm_paths;
    // The census of the matched rows and of the 3 below them that its window reaches.
    const cv::Range census_rows(0, std::min(l.rows, rows + 3));
    const int keep = k == 0 && n > 1 ? std::min(rows, fine_rows) : rows;
    cv::Mat disp16 = matchLevel(censusTransform(l.rowRange(census_rows)), censusTransform(r.rowRange(census_rows)),
                                intervals, rows, keep, l.rows, penalties);
    if (!params_.fill_left_border) invalidateLeftBand(&disp16);
    cv::Mat disp = toPixels(disp16, params_.speckle_window >> (2 * k), params_.speckle_range, &speckles_);
    if (per_level) (*per_level)[static_cast<size_t>(k)] = disp.clone();
    if (k > 0) coarser_own = disp.clone();  // the finest level guides no other
    if (!coarser.empty()) fillHolesFromCoarser(disp, coarser, params_.fill_max_excess);
    coarser = disp;
  }
  return coarser;
}

}  // namespace satloc::stereo
