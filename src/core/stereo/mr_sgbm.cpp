#include "satloc/stereo/mr_sgbm.h"

#include "satloc/stereo/bounded_sgm.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace satloc::stereo {
namespace {

int roundUp16(int n) { return std::max(16, (n + 15) / 16 * 16); }

int cvMode(SgbmMode mode) {
  switch (mode) {
    case SgbmMode::kSgbm: return cv::StereoSGBM::MODE_SGBM;
    case SgbmMode::kThreeWay: return cv::StereoSGBM::MODE_SGBM_3WAY;
    case SgbmMode::kHh4: return cv::StereoSGBM::MODE_HH4;
    case SgbmMode::kBounded: break;
  }
  return cv::StereoSGBM::MODE_SGBM_3WAY;
}

cv::Mat toGrey(const cv::Mat& image, const char* which) {
  if (image.empty()) throw StereoError(std::string("stereo: the ") + which + " image is empty");
  if (image.type() == CV_8UC1) return image;
  if (image.type() == CV_8UC3) {
    cv::Mat grey;
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    return grey;
  }
  throw StereoError(std::string("stereo: the ") + which +
                    " image must be 8-bit grey or BGR (CV_8UC1 or CV_8UC3)");
}

}  // namespace

SgbmMode sgbmModeFromString(const std::string& name) {
  if (name == "sgbm") return SgbmMode::kSgbm;
  if (name == "3way") return SgbmMode::kThreeWay;
  if (name == "hh4") return SgbmMode::kHh4;
  if (name == "tsgm") return SgbmMode::kBounded;
  throw StereoError("stereo: mode '" + name + "' is not one of sgbm, 3way, hh4, tsgm");
}

void StereoParams::validate() const {
  auto fail = [](const std::string& what) { throw StereoError("stereo: parameter " + what); };
  if (levels < 1 || levels > 6) fail("levels must be in 1..6");
  if (num_disparities < 1 || num_disparities > 1024) fail("num_disparities must be in 1..1024");
  if (fine_disparities < 0 || fine_disparities > 1024) fail("fine_disparities must be in 0..1024 (0 = num_disparities)");
  if (block_size < 1 || block_size > 11 || block_size % 2 == 0)
    fail("block_size must be odd and in 1..11");
  if (p1 < 0 || p2 < 0) fail("p1 and p2 must be >= 0 (0 = automatic)");
  if (p1 > 0 && p2 > 0 && p2 <= p1) fail("p2 must be greater than p1");
  if (uniqueness_ratio < 0 || uniqueness_ratio > 100) fail("uniqueness_ratio must be in 0..100");
  if (pre_filter_cap < 1 || pre_filter_cap > 63) fail("pre_filter_cap must be in 1..63");
  if (speckle_window < 0) fail("speckle_window must be >= 0");
  if (speckle_range < 0.0) fail("speckle_range must be >= 0");
  if (threads < 0 || threads > 256) fail("threads must be in 0..256 (0 = OpenCV's thread count)");
  if (!(roi_top_fraction >= 0.0 && roi_top_fraction < roi_bottom_fraction &&
        roi_bottom_fraction <= 1.0))
    fail("roi_top_fraction and roi_bottom_fraction need 0 <= top < bottom <= 1");
  // Only a pyramid uses it: single-level SGBM matches the whole region whatever it says.
  if (levels > 1 && !(fine_bottom_fraction > roi_top_fraction && fine_bottom_fraction <= roi_bottom_fraction))
    fail("fine_bottom_fraction needs roi_top_fraction < fine_bottom_fraction <= roi_bottom_fraction");
  if (search_width < 1 || search_width > 1024) fail("search_width must be in 1..1024");
  if (search_margin < 0 || search_margin > 64) fail("search_margin must be in 0..64");
  if (sgm_paths != 4 && sgm_paths != 8) fail("sgm_paths must be 4 or 8");
  if (fine_sgm_paths != 4 && fine_sgm_paths != 8) fail("fine_sgm_paths must be 4 or 8");
  if (mode == SgbmMode::kBounded && (p1 > 4000 || p2 > 4000)) fail("p1 and p2 must be <= 4000 with mode tsgm");
}

MrSgbm::MrSgbm(const StereoParams& params) : params_(params) {
  params_.validate();
  const int area = params_.block_size * params_.block_size;
  // OpenCV's recommended penalties for one grey channel, which is what compute() matches.
  const int p1 = params_.p1 > 0 ? params_.p1 : 8 * area;
  const int p2 = params_.p2 > 0 ? params_.p2 : std::max(32 * area, p1 + 1);
  stripes_ = params_.threads > 0 ? params_.threads : std::max(1, cv::getNumThreads());
  max_disparity_ = roundUp16(params_.num_disparities) - 1;
  if (params_.mode == SgbmMode::kBounded) {
    bounded_ = std::make_shared<BoundedSgm>(params_);
    level_disparities_ = bounded_->levelRanges();
    return;
  }
  const int fine = params_.levels > 1 && params_.fine_disparities > 0
                       ? std::min(params_.fine_disparities, params_.num_disparities)
                       : params_.num_disparities;
  for (int k = 0; k < params_.levels; ++k) {
    const int nd = roundUp16(k == 0 ? fine : static_cast<int>(std::ceil(params_.num_disparities / std::pow(2.0, k))));
    level_disparities_.push_back(nd);
    matchers_.emplace_back();
    // One matcher per task: a cv::StereoSGBM keeps buffers and must not run twice at once.
    // Speckles are filtered per level in compute(), with the window scaled per level.
    for (int s = 0; s < (k == 0 ? stripes_ : 1); ++s) {
      matchers_[k].push_back(cv::StereoSGBM::create(0, nd, params_.block_size, p1, p2,
                                                    params_.lr_max_diff, params_.pre_filter_cap,
                                                    params_.uniqueness_ratio, 0, 0,
                                                    cvMode(params_.mode)));
    }
  }
}

cv::Range MrSgbm::roiRows(int height) const {
  const int top = std::clamp(static_cast<int>(std::lround(params_.roi_top_fraction * height)), 0, height);
  const int bottom =
      std::clamp(static_cast<int>(std::lround(params_.roi_bottom_fraction * height)), top, height);
  return {top, bottom};
}

int MrSgbm::fineRows(int height) const {
  const cv::Range roi = roiRows(height);
  if (params_.levels == 1) return roi.size();
  const int bottom = static_cast<int>(std::lround(params_.fine_bottom_fraction * height));
  return std::clamp(bottom, std::min(roi.start + 1, roi.end), roi.end) - roi.start;
}

void MrSgbm::matchTask(const Task& task, const std::vector<cv::Mat>& pyr_left,
                       const std::vector<cv::Mat>& pyr_right, std::vector<cv::Mat>& disp16) {
  const int nd = level_disparities_[task.level];
  const int pad = params_.fill_left_border ? nd : 0;
  const cv::Range in = task.input_rows;
  cv::Mat l = pyr_left[task.level].rowRange(in), r = pyr_right[task.level].rowRange(in);
  if (pad > 0) {
    cv::copyMakeBorder(l, l, 0, 0, pad, 0, cv::BORDER_REPLICATE);
    cv::copyMakeBorder(r, r, 0, 0, pad, 0, cv::BORDER_REPLICATE);
  }
  cv::Mat d;
  matchers_[task.level][task.matcher]->compute(l, r, d);
  const cv::Range out = task.output_rows;
  d(cv::Range(out.start - in.start, out.end - in.start), cv::Range(pad, d.cols))
      .copyTo(disp16[task.level].rowRange(out));
}

cv::Mat MrSgbm::compute(const cv::Mat& left, const cv::Mat& right) {
  return compute(left, right, nullptr);
}

std::vector<MrSgbm::Task> MrSgbm::planTasks(const std::vector<cv::Mat>& pyr_left, int fine_rows) const {
  // Level 0 carries about 7/8 of the work, so it is cut into row stripes, one per thread,
  // which overlap so that SGBM's vertical aggregation settles before the kept rows (OpenCV's
  // SGBM_3WAY stripes its image in the same way).
  const int overlap = 2 * params_.block_size + 16;
  const int rows0 = fine_rows, all_rows0 = pyr_left[0].rows;
  const int stripes = rows0 >= 4 * overlap * stripes_ ? stripes_ : 1;
  // The coarse levels run after the last stripe on the same thread, so that stripe is made
  // shorter by their work (SGBM's work grows with pixels x disparities) to even the threads.
  auto work = [&](size_t k) {
    return static_cast<double>(k == 0 ? static_cast<size_t>(rows0) * pyr_left[0].cols : pyr_left[k].total()) *
           level_disparities_[k];
  };
  double coarse = 0.0;
  for (size_t k = 1; k < pyr_left.size(); ++k) coarse += work(k);
  const double per_thread = (work(0) + coarse) / stripes;
  const double last = stripes > 1 ? std::max(0.5 / stripes, (per_thread - coarse) / work(0)) : 1.0;
  std::vector<Task> tasks;
  for (int s = 0; s < stripes; ++s) {
    const double share = (1.0 - last) / std::max(1, stripes - 1);
    const int a = s == 0 ? 0 : static_cast<int>(std::lround(rows0 * share * s));
    const int b = s == stripes - 1 ? rows0 : static_cast<int>(std::lround(rows0 * share * (s + 1)));
    // The input runs on below the last matched row, so that the rows above see their context.
    tasks.push_back({0, s, {a, b}, {std::max(0, a - overlap), std::min(all_rows0, b + overlap)}});
  }
  for (size_t k = 1; k < pyr_left.size(); ++k) {
    const cv::Range all(0, pyr_left[k].rows);
    tasks.push_back({static_cast<int>(k), 0, all, all});
  }
  return tasks;
}

cv::Mat MrSgbm::compute(const cv::Mat& left, const cv::Mat& right, std::vector<cv::Mat>* per_level) {
  const cv::Mat grey_left = toGrey(left, "left");
  const cv::Mat grey_right = toGrey(right, "right");
  if (grey_left.size() != grey_right.size())
    throw StereoError("stereo: left and right images differ in size");
  const cv::Range rows = roiRows(grey_left.rows);
  std::vector<cv::Mat> pyr_left{grey_left.rowRange(rows)}, pyr_right{grey_right.rowRange(rows)};
  const int block = params_.block_size;
  if (pyr_left[0].cols < block + 16 || pyr_left[0].rows < block)
    throw StereoError("stereo: the image region of interest is too small to match");
  if (bounded_) {
    cv::Mat disp;
    auto run = [&] { disp = bounded_->compute(pyr_left[0], pyr_right[0], fineRows(grey_left.rows), per_level); };
    if (stripes_ == 1) {
      // In a one-element parallel region OpenCV runs its own calls (pyramids, filters) on
      // this thread too, instead of waking its pool for each small image.
      cv::parallel_for_(cv::Range(0, 1), [&](const cv::Range&) { run(); });
    } else {
      run();
    }
    return inImage(disp, grey_left.size(), rows);
  }
  for (int k = 1; k < params_.levels; ++k) {
    cv::Mat l, r;
    cv::pyrDown(pyr_left.back(), l);
    cv::pyrDown(pyr_right.back(), r);
    // Coarser levels than this would carry almost no pixels; they are skipped.
    if (l.cols < level_disparities_[k] + block || l.rows < 2 * block) break;
    pyr_left.push_back(l);
    pyr_right.push_back(r);
  }
  const size_t n = pyr_left.size();
  std::vector<cv::Mat> disp16(n);
  for (size_t k = 0; k < n; ++k) disp16[k].create(pyr_left[k].size(), CV_16SC1);
  disp16[0].setTo(-16);  // invalid (CV_16S carries 4 fractional bits) below the fine rows
  // The levels (and the stripes of level 0) are independent tasks: with threads != 1, of one
  // parallel loop.
  // Within a task OpenCV runs SGBM serially, as it does for any nested parallel loop; this
  // balances the 2 cores better than levels on their own threads, which would leave the
  // full-resolution level, most of the work, on one core.
  const std::vector<Task> tasks = planTasks(pyr_left, fineRows(grey_left.rows));
  if (stripes_ == 1) {
    // Every task on the calling thread. A one-element cv::parallel_for_ runs its body right
    // here, as a parallel region, inside which OpenCV runs each StereoSGBM serially too (a
    // plain loop would let SGBM_3WAY spread itself over the threads again).
    cv::parallel_for_(cv::Range(0, 1), [&](const cv::Range&) {
      for (const Task& task : tasks) matchTask(task, pyr_left, pyr_right, disp16);
    });
  } else {
    cv::parallel_for_(cv::Range(0, static_cast<int>(tasks.size())), [&](const cv::Range& range) {
      for (int t = range.start; t < range.end; ++t) matchTask(tasks[t], pyr_left, pyr_right, disp16);
    }, static_cast<double>(tasks.size()));
  }
  std::vector<cv::Mat> disp(n);
  for (size_t k = 0; k < n; ++k) {
    // A blob of A pixels at full resolution covers A / 4^k pixels at level k.
    const int window = params_.speckle_window >> (2 * k);
    // CV_16S disparities carry 4 fractional bits: the invalid value is -16, steps scale by 16.
    removeSpeckles(disp16[k], -16, window, cvRound(params_.speckle_range * 16.0), &speckles_);
    disp16[k].convertTo(disp[k], CV_32F, 1.0 / 16.0);
    disp[k].setTo(kInvalidDisparity, disp[k] < 0.0f);
  }
  if (per_level) {
    per_level->clear();
    for (const auto& d : disp) per_level->push_back(d.clone());
  }
  for (size_t k = n - 1; k > 0; --k) fillHolesFromCoarser(disp[k - 1], disp[k], params_.fill_max_excess);
  return inImage(disp[0], grey_left.size(), rows);
}

cv::Mat MrSgbm::inImage(const cv::Mat& roi_disparity, cv::Size size, cv::Range rows) const {
  CV_Assert(roi_disparity.type() == CV_32FC1 && roi_disparity.cols == size.width &&
            roi_disparity.rows == rows.size());
  cv::Mat out(size, CV_32FC1);
  out.rowRange(0, rows.start).setTo(kInvalidDisparity);
  out.rowRange(rows.end, size.height).setTo(kInvalidDisparity);
  // A coarse level searches a range that, scaled up, may exceed the full-resolution one.
  const auto max_disparity = static_cast<float>(maxDisparity());
  for (int y = 0; y < roi_disparity.rows; ++y) {
    const float* in = roi_disparity.ptr<float>(y);
    float* o = out.ptr<float>(rows.start + y);
    for (int x = 0; x < size.width; ++x) o[x] = in[x] > max_disparity ? kInvalidDisparity : in[x];
  }
  return out;
}

void fillHolesFromCoarser(cv::Mat& fine, const cv::Mat& coarse, double max_excess) {
  CV_Assert(fine.type() == CV_32FC1 && coarse.type() == CV_32FC1 && !coarse.empty());
  // Nearest-neighbour rather than bilinear or edge-aware upsampling: each filled value is
  // then a real coarse measurement, never a blend of a foreground and a background
  // disparity (a flying pixel at a depth edge) nor of a valid and an invalid one.
  cv::Mat up;
  cv::resize(coarse, up, fine.size(), 0, 0, cv::INTER_NEAREST);
  std::vector<float> left_valid(fine.cols);
  for (int v = 0; v < fine.rows; ++v) {
    float* f = fine.ptr<float>(v);
    const float* c = up.ptr<float>(v);
    // The nearest valid fine disparity to the left of each pixel (NaN if none) ...
    float last = NAN;
    for (int u = 0; u < fine.cols; ++u) {
      left_valid[u] = last;
      if (f[u] >= 0.0f) last = f[u];
    }
    // ... and, in the backward pass, to the right; holes are filled in that pass.
    last = NAN;
    for (int u = fine.cols - 1; u >= 0; --u) {
      if (f[u] >= 0.0f) {
        last = f[u];
        continue;
      }
      if (!(c[u] >= 0.0f)) continue;
      const float candidate = 2.0f * c[u];
      // A missing (NaN) side is ignored, as std::fmin does (inline: fmin is a library call
      // with the baseline ISA); with no valid neighbour at all the hole is filled.
      const float l = left_valid[u];
      const float background = std::isnan(l) ? last : std::isnan(last) ? l : std::min(l, last);
      if (max_excess >= 0.0 && candidate > background + max_excess) continue;
      f[u] = candidate;
    }
  }
}

double disparityDensity(const cv::Mat& disparity, const cv::Mat& mask) {
  CV_Assert(disparity.type() == CV_32FC1);
  const cv::Mat valid = disparity >= 0.0f;
  if (mask.empty()) return static_cast<double>(cv::countNonZero(valid)) / disparity.total();
  CV_Assert(mask.size() == disparity.size() && mask.type() == CV_8UC1);
  const int counted = cv::countNonZero(mask);
  return counted == 0 ? 0.0 : static_cast<double>(cv::countNonZero(valid & mask)) / counted;
}

}  // namespace satloc::stereo
