// Search intervals of the coarse-to-fine SGM (satloc/stereo/bounded_sgm.h).
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "satloc/stereo/bounded_sgm.h"

namespace satloc::stereo {

SearchIntervals SearchIntervals::full(int rows, int cols, int range) {
  SearchIntervals s;
  s.setFull(rows, cols, range);
  return s;
}

void SearchIntervals::setFull(int level_rows, int level_cols, int level_range) {
  rows = level_rows;
  cols = level_cols;
  range = level_range;
  const size_t n = static_cast<size_t>(rows) * cols;
  lo.assign(n, 0);
  width.assign(n, static_cast<int16_t>(range));
  index();
}

SearchIntervals SearchIntervals::band(int first, int last) const {
  SearchIntervals s;
  s.rows = last - first;
  s.cols = cols;
  s.range = range;
  const size_t a = static_cast<size_t>(first) * cols, b = static_cast<size_t>(last) * cols;
  s.lo.assign(lo.begin() + a, lo.begin() + b);
  s.width.assign(width.begin() + a, width.begin() + b);
  s.index();
  return s;
}

void SearchIntervals::index() {
  start.resize(width.size() + 1);
  start[0] = 0;
  for (size_t i = 0; i < width.size(); ++i) start[i + 1] = start[i] + width[i];
}

SearchIntervals intervalsFromCoarser(const cv::Mat& coarse, cv::Size fine_size, int range, int min_width,
                                     int margin) {
  SearchIntervals s;
  intervalsFromCoarser(coarse, fine_size, range, min_width, margin, &s);
  return s;
}

void intervalsFromCoarser(const cv::Mat& coarse, cv::Size fine_size, int range, int min_width, int margin,
                          SearchIntervals* out) {
  CV_Assert(coarse.type() == CV_32FC1 && !coarse.empty() && range % 16 == 0 && range > 0);
  // The smallest and largest disparity of each 5 x 5 coarse neighbourhood, and whether all of
  // it is valid. A hole nearby (no match, or a failed left-right check: an occlusion, a
  // thin structure the coarse level lost) makes the coarse level's neighbours unreliable
  // guides; there the finer level searches the whole range (3 x 3 neighbourhoods that only
  // skipped the holes left the full-resolution level on Middlebury Aloe at about twice the
  // bad pixels of a full search).
  cv::Mat low = coarse.clone(), high;
  low.setTo(std::numeric_limits<float>::max(), coarse < 0.0f);  // not used where a hole is near
  const cv::Mat kernel = cv::Mat::ones(5, 5, CV_8U);
  cv::erode(low, low, kernel, cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  cv::dilate(coarse, high, kernel, cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  cv::Mat all_valid = coarse >= 0.0f;
  cv::erode(all_valid, all_valid, kernel, cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  const int least = std::min(range, std::max(16, (min_width + 15) / 16 * 16));
  SearchIntervals& s = *out;
  s.rows = fine_size.height;
  s.cols = fine_size.width;
  s.range = range;
  s.lo.resize(static_cast<size_t>(s.rows) * s.cols);
  s.width.resize(s.lo.size());
  // Every fine pixel of a coarse one (its 2 x 2 block) gets the same interval: one per
  // coarse pixel of a row, then copied.
  std::vector<int16_t> row_lo(static_cast<size_t>(coarse.cols)), row_width(row_lo.size());
  int last_cy = -1;
  for (int y = 0; y < s.rows; ++y) {
    const int cy = std::min(y / 2, coarse.rows - 1);
    if (cy != last_cy) {
      last_cy = cy;
      const float* lo_row = low.ptr<float>(cy);
      const float* hi_row = high.ptr<float>(cy);
      const uint8_t* ok_row = all_valid.ptr<uint8_t>(cy);
      for (int cx = 0; cx < coarse.cols; ++cx) {
        if (!ok_row[cx]) {  // a hole in the coarse neighbourhood: the whole range
          row_lo[cx] = 0;
          row_width[cx] = static_cast<int16_t>(range);
          continue;
        }
        const float a = 2.0f * lo_row[cx] - margin, b = 2.0f * hi_row[cx] + margin;
        const int need = static_cast<int>(std::ceil(b - a)) + 1;
        const int w = std::min(range, std::max(least, (need + 15) / 16 * 16));
        const int first = static_cast<int>(std::floor(0.5f * (a + b) - 0.5f * (w - 1) + 0.5f));
        row_lo[cx] = static_cast<int16_t>(std::clamp(first, 0, range - w));
        row_width[cx] = static_cast<int16_t>(w);
      }
    }
    int16_t* lo = s.lo.data() + static_cast<size_t>(y) * s.cols;
    int16_t* width = s.width.data() + static_cast<size_t>(y) * s.cols;
    if (y > 0 && cy == std::min((y - 1) / 2, coarse.rows - 1)) {  // the row above's intervals
      std::copy(lo - s.cols, lo, lo);
      std::copy(width - s.cols, width, width);
      continue;
    }
    // Each coarse pixel's twice (the last one's for the columns beyond).
    const int pairs = std::min(coarse.cols, s.cols / 2);
    for (int cx = 0; cx < pairs; ++cx) {
      lo[2 * cx] = lo[2 * cx + 1] = row_lo[static_cast<size_t>(cx)];
      width[2 * cx] = width[2 * cx + 1] = row_width[static_cast<size_t>(cx)];
    }
    for (int x = 2 * pairs; x < s.cols; ++x) {
      const int cx = std::min(x / 2, coarse.cols - 1);
      lo[x] = row_lo[static_cast<size_t>(cx)];
      width[x] = row_width[static_cast<size_t>(cx)];
    }
  }
  s.index();
}

}  // namespace satloc::stereo
