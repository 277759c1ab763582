#pragma once
// Synthetic rectified pairs with known disparities, and their scores, for the stereo gtests
// (test_stereo*.cpp).
#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "satloc/stereo/mr_sgbm.h"

namespace stereo_test {

using satloc::stereo::StereoParams;

// A rectified pair seeing a textured disparity plane d(u, v) = a + b u + c v (in left
// pixels). The texture is seeded noise blurred by about 1 px, rendered at 4x and area-averaged
// down as a camera integrates over its pixels, so that both images are equally sharp at
// any sub-pixel shift. The left pixel u_l appears in the right image at u_r = u_l - d, so
// u_l = (u_r + a + c v) / (1 - b).
struct Pair {
  cv::Mat left, right;
};
// The 8-bit pair of `size` that a camera integrating over its pixels sees of two float images
// rendered at a multiple of it (area averaging).
inline Pair downsampledPair(const cv::Mat& left_fine, const cv::Mat& right_fine, cv::Size size) {
  cv::Mat l, r;
  cv::resize(left_fine, l, size, 0, 0, cv::INTER_AREA);
  cv::resize(right_fine, r, size, 0, 0, cv::INTER_AREA);
  Pair p;
  l.convertTo(p.left, CV_8U);
  r.convertTo(p.right, CV_8U);
  return p;
}

inline Pair renderPlane(cv::Size size, double a, double b, double c, uint64_t seed) {
  const int s = 4;
  cv::RNG rng(seed);
  cv::Mat noise(size * s, CV_32F);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 255.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 1.0 * s);
  cv::normalize(noise, noise, 0, 255, cv::NORM_MINMAX);
  cv::Mat map_x(noise.size(), CV_32F), map_y(noise.size(), CV_32F);
  for (int y = 0; y < noise.rows; ++y) {
    for (int x = 0; x < noise.cols; ++x) {
      // Fine pixel centre -> image coordinates -> left image position -> fine pixel.
      const double u = (x + 0.5) / s - 0.5, v = (y + 0.5) / s - 0.5;
      map_x.at<float>(y, x) = static_cast<float>(((u + a + c * v) / (1.0 - b) + 0.5) * s - 0.5);
      map_y.at<float>(y, x) = static_cast<float>(y);
    }
  }
  cv::Mat warped;
  cv::remap(noise, warped, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return downsampledPair(noise, warped, size);
}

// Seeded noise blurred by about 1 px at 4x the size `size` (see renderPlane).
inline cv::Mat noise4x(cv::Size size, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat noise(size * 4, CV_32F);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 255.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 4.0);
  cv::normalize(noise, noise, 0, 255, cv::NORM_MINMAX);
  return noise;
}

// A fronto-parallel background at disparity d_back and, in front of it, a textured square
// `square` (left-image pixels) at d_front. The background strip of width d_front - d_back
// left of the square is seen by the left camera only: an occlusion.
inline Pair renderOcclusion(cv::Size size, double d_back, double d_front, cv::Rect square) {
  const cv::Mat back = noise4x(size, 21), front = noise4x(size, 22);
  const int s = 4;
  cv::Mat left4 = back.clone(), right4(back.size(), CV_32F);
  const cv::Rect sq4(square.x * s, square.y * s, square.width * s, square.height * s);
  front(sq4).copyTo(left4(sq4));
  for (int y = 0; y < right4.rows; ++y) {
    for (int x = 0; x < right4.cols; ++x) {
      // The right pixel x sees the left position x + d (fine pixels): the square if it covers it.
      const int xf = x + static_cast<int>(d_front * s), xb = x + static_cast<int>(d_back * s);
      const bool on_square = sq4.contains({xf, y});
      right4.at<float>(y, x) = on_square ? front.at<float>(y, xf) : back.at<float>(y, std::min(xb, back.cols - 1));
    }
  }
  return downsampledPair(left4, right4, size);
}

inline StereoParams fullFrame(int levels) {
  StereoParams p;
  p.levels = levels;
  p.num_disparities = 32;
  p.roi_top_fraction = 0.0;
  p.fine_bottom_fraction = 1.0;
  return p;
}

struct PlaneErrors {
  double density = 0.0;      // share of the pixels with a match that have a disparity
  double median_abs = 0.0;   // px
  double within_quarter = 0.0;  // share of the valid pixels within 0.25 px of the truth
  double within_half = 0.0;     // ... within 0.5 px
};

// Scores a disparity against the plane on the pixels whose match lies inside the right image
// (u - d >= margin), away from the image borders.
inline PlaneErrors scorePlane(const cv::Mat& disp, double a, double b, double c, int margin) {
  size_t n = 0;
  std::vector<double> err;
  for (int v = margin; v < disp.rows - margin; ++v) {
    for (int u = margin; u < disp.cols - margin; ++u) {
      const double truth = a + b * u + c * v;
      if (u - truth < margin) continue;
      ++n;
      const float d = disp.at<float>(v, u);
      if (d >= 0) err.push_back(std::abs(d - truth));
    }
  }
  PlaneErrors e;
  if (err.empty()) return e;
  std::sort(err.begin(), err.end());
  e.density = static_cast<double>(err.size()) / n;
  e.median_abs = err[err.size() / 2];
  auto share = [&](double t) {
    return static_cast<double>(std::upper_bound(err.begin(), err.end(), t) - err.begin()) / err.size();
  };
  e.within_quarter = share(0.25);
  e.within_half = share(0.5);
  return e;
}

}  // namespace stereo_test
