#include "satloc/stereo/disparity_scores.h"

#include <cmath>

namespace satloc::stereo {

DisparityScores scoreDisparity(const cv::Mat& disparity, const cv::Mat& ground_truth,
                               const cv::Mat& region, double bad_threshold_px) {
  CV_Assert(disparity.type() == CV_32FC1 && disparity.size() == ground_truth.size());
  CV_Assert(region.empty() || (region.type() == CV_8UC1 && region.size() == disparity.size()));
  cv::Mat gt;
  ground_truth.convertTo(gt, CV_32F);
  size_t with_gt = 0, with_both = 0, bad = 0;
  double abs_sum = 0.0;
  for (int v = 0; v < gt.rows; ++v) {
    const float* g = gt.ptr<float>(v);
    const float* d = disparity.ptr<float>(v);
    const uint8_t* r = region.empty() ? nullptr : region.ptr<uint8_t>(v);
    for (int u = 0; u < gt.cols; ++u) {
      if ((r && !r[u]) || !std::isfinite(g[u]) || !(g[u] > 0.0f)) continue;
      ++with_gt;
      if (!(d[u] >= 0.0f)) continue;
      ++with_both;
      const double err = std::abs(d[u] - g[u]);
      abs_sum += err;
      bad += err > bad_threshold_px;
    }
  }
  DisparityScores s;
  s.ground_truth_pixels = with_gt;
  if (with_gt > 0) s.density_pct = 100.0 * with_both / with_gt;
  if (with_both > 0) {
    s.bad3_pct = 100.0 * bad / with_both;
    s.mae_px = abs_sum / with_both;
  }
  return s;
}

}  // namespace satloc::stereo
