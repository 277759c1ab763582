#include "satloc/odometry/features.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <opencv2/core/hal/hal.hpp>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace satloc {
namespace odometry {
namespace {

// Sampling offsets of the descriptor: a 4x4 lattice over an 11x11 window. Like libviso2,
// the gradients (not the intensities) are sampled, so a brightness offset between the two
// cameras does not change the descriptor.
constexpr int kLattice[4] = {-5, -2, 2, 5};

// A Sobel gradient (3x3, as cv::Sobel's) scaled into 8 bits with 128 as zero, rounded as
// convertTo(CV_8U, 0.25, 128) rounds, so that the descriptor distance is a plain byte SAD.
inline std::uint8_t scaled_gradient(int g) {
  return cv::saturate_cast<std::uint8_t>(static_cast<float>(g) * 0.25f + 128.f);
}

// The gradients at the lattice's points only: whole-frame gradient images cost two passes over
// four images a frame for the ~50 thousand samples the features take. A feature lies at least
// 7 px inside the image (detect_features' border), so each 3x3 neighbourhood is inside it.
Descriptor describe(const cv::Mat& grey, int u, int v) {
  Descriptor d{};
  const std::ptrdiff_t step = static_cast<std::ptrdiff_t>(grey.step);
  int k = 0;
  for (int oy : kLattice) {
    const std::uint8_t* row = grey.ptr<std::uint8_t>(v + oy);
    for (int ox : kLattice) {
      const std::uint8_t* c = row + u + ox;
      const std::uint8_t* a = c - step;  // the row above
      const std::uint8_t* b = c + step;  // the row below
      const int gu = (a[1] - a[-1]) + 2 * (c[1] - c[-1]) + (b[1] - b[-1]);
      const int gv = (b[-1] + 2 * b[0] + b[1]) - (a[-1] + 2 * a[0] + a[1]);
      d[k] = scaled_gradient(gu);
      d[k + 16] = scaled_gradient(gv);
      ++k;
    }
  }
  return d;
}

// Shi-Tomasi corners: 3x3 local maxima of the smaller eigenvalue of the structure tensor.
// Unlike FAST, which needs a contiguous arc of clearly brighter or darker pixels, it
// responds to the smooth, low-contrast grain of asphalt; the bucketing keeps the best.
std::vector<cv::KeyPoint> min_eigen_corners(const cv::Mat& grey, const FeatureParams& params, int border) {
  cv::Mat eig, dilated;
  cv::cornerMinEigenVal(grey, eig, std::max(3, params.eigen_block_px), 3);
  cv::dilate(eig, dilated, cv::Mat());
  std::vector<cv::KeyPoint> corners;
  const float threshold = static_cast<float>(params.min_eigen_threshold);
  for (int v = border; v < grey.rows - border; ++v) {
    const float* e = eig.ptr<float>(v);
    const float* d = dilated.ptr<float>(v);
    for (int u = border; u < grey.cols - border; ++u) {
      if (e[u] > threshold && e[u] >= d[u]) corners.emplace_back(static_cast<float>(u), static_cast<float>(v), 7.f, -1.f, e[u]);
    }
  }
  return corners;
}

// Inline within this file: descriptor_distance, an exported symbol of a shared library, is
// called through the PLT.
inline int sad32(const Descriptor& a, const Descriptor& b) {
#if defined(__SSE2__)
  // Inlined PSADBW: the matcher compares each feature with dozens of candidates, and a
  // library call per 32-byte comparison cost more than the comparison itself.
  const __m128i a0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a.data()));
  const __m128i a1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a.data() + 16));
  const __m128i b0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b.data()));
  const __m128i b1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b.data() + 16));
  const __m128i s = _mm_add_epi64(_mm_sad_epu8(a0, b0), _mm_sad_epu8(a1, b1));
  return _mm_cvtsi128_si32(s) + _mm_extract_epi16(s, 4);
#else
  return cv::hal::normL1_(a.data(), b.data(), kDescriptorBytes);
#endif
}

}  // namespace

int descriptor_distance(const Descriptor& a, const Descriptor& b) { return sad32(a, b); }

FeatureSet::FeatureSet(std::vector<Feature> features, cv::Size image_size, int cell_px)
    : features_(std::move(features)), image_size_(image_size), cell_px_(std::max(1, cell_px)) {
  cols_ = (image_size_.width + cell_px_ - 1) / cell_px_;
  rows_ = (image_size_.height + cell_px_ - 1) / cell_px_;
  const int cells = cols_ * rows_;
  cell_start_.assign(static_cast<std::size_t>(cells) + 1, 0);
  std::vector<int> cell_of(features_.size());
  for (std::size_t i = 0; i < features_.size(); ++i) {
    const int cx = std::clamp(static_cast<int>(features_[i].u) / cell_px_, 0, cols_ - 1);
    const int cy = std::clamp(static_cast<int>(features_[i].v) / cell_px_, 0, rows_ - 1);
    cell_of[i] = cy * cols_ + cx;
    ++cell_start_[static_cast<std::size_t>(cell_of[i]) + 1];
  }
  for (int c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_items_.resize(features_.size());
  std::vector<int> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (std::size_t i = 0; i < features_.size(); ++i) cell_items_[fill[cell_of[i]]++] = static_cast<int>(i);
  cell_uv_.resize(features_.size());
  cell_descriptors_.resize(features_.size());
  for (std::size_t k = 0; k < cell_items_.size(); ++k) {
    const Feature& f = features_[static_cast<std::size_t>(cell_items_[k])];
    cell_uv_[k] = {f.u, f.v};
    cell_descriptors_[k] = f.descriptor;
  }
}

int FeatureSet::best_match(const Descriptor& d, float u_min, float u_max, float v_min, float v_max,
                           int max_distance) const {
  if (features_.empty() || u_max < u_min || v_max < v_min) return -1;
  const int cx0 = std::clamp(static_cast<int>(std::floor(u_min)) / cell_px_, 0, cols_ - 1);
  const int cx1 = std::clamp(static_cast<int>(std::floor(u_max)) / cell_px_, 0, cols_ - 1);
  const int cy0 = std::clamp(static_cast<int>(std::floor(v_min)) / cell_px_, 0, rows_ - 1);
  const int cy1 = std::clamp(static_cast<int>(std::floor(v_max)) / cell_px_, 0, rows_ - 1);
  if (u_max < 0 || v_max < 0 || u_min >= image_size_.width || v_min >= image_size_.height) return -1;
  int best = -1;
  int best_distance = max_distance + 1;
  for (int cy = cy0; cy <= cy1; ++cy) {
    for (int cx = cx0; cx <= cx1; ++cx) {
      const int c = cy * cols_ + cx;
      for (int k = cell_start_[c]; k < cell_start_[c + 1]; ++k) {
        const cv::Point2f& p = cell_uv_[static_cast<std::size_t>(k)];
        if (p.x < u_min || p.x > u_max || p.y < v_min || p.y > v_max) continue;
        const int dist = sad32(d, cell_descriptors_[static_cast<std::size_t>(k)]);
        if (dist < best_distance) {
          best_distance = dist;
          best = cell_items_[k];
        }
      }
    }
  }
  return best;
}

FeatureSet detect_features(const cv::Mat& grey, const FeatureParams& params) {
  if (grey.empty() || grey.type() != CV_8UC1) {
    throw std::invalid_argument("detect_features: expected a non-empty 8-bit grey image (CV_8UC1)");
  }
  const int border = std::max(params.border_px, 7);  // the descriptor reaches 6 px out
  if (grey.cols <= 2 * border || grey.rows <= 2 * border) {
    throw std::invalid_argument("detect_features: image " + std::to_string(grey.cols) + "x" +
                                std::to_string(grey.rows) + " is smaller than twice the border");
  }
  std::vector<cv::KeyPoint> corners;
  if (params.detector == Detector::kFast) {
    cv::FAST(grey, corners, params.fast_threshold, true);
  } else {
    corners = min_eigen_corners(grey, params, border);
  }

  // Bucketing spreads the features uniformly: textured areas cannot take all of them.
  const int bucket = std::max(1, params.bucket_size_px);
  const int bcols = (grey.cols + bucket - 1) / bucket;
  const int brows = (grey.rows + bucket - 1) / bucket;
  std::vector<std::vector<int>> buckets(static_cast<std::size_t>(bcols * brows));
  for (std::size_t i = 0; i < corners.size(); ++i) {
    const cv::Point2f& p = corners[i].pt;
    if (p.x < border || p.y < border || p.x >= grey.cols - border || p.y >= grey.rows - border) continue;
    buckets[static_cast<std::size_t>(static_cast<int>(p.y) / bucket * bcols + static_cast<int>(p.x) / bucket)]
        .push_back(static_cast<int>(i));
  }
  std::vector<Feature> features;
  features.reserve(buckets.size() * static_cast<std::size_t>(std::max(0, params.bucket_max_features)));
  const auto stronger = [&](int a, int b) { return corners[a].response > corners[b].response; };
  for (auto& members : buckets) {
    const std::size_t keep = std::min(members.size(), static_cast<std::size_t>(std::max(0, params.bucket_max_features)));
    std::partial_sort(members.begin(), members.begin() + static_cast<long>(keep), members.end(), stronger);
    for (std::size_t k = 0; k < keep; ++k) {
      const cv::KeyPoint& kp = corners[static_cast<std::size_t>(members[k])];
      Feature f;
      f.u = kp.pt.x;
      f.v = kp.pt.y;
      f.response = kp.response;
      f.descriptor = describe(grey, static_cast<int>(kp.pt.x), static_cast<int>(kp.pt.y));
      features.push_back(f);
    }
  }
  return FeatureSet(std::move(features), grey.size());
}

}  // namespace odometry
}  // namespace satloc
