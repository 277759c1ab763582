#include "satloc/sim/motion_blur.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

namespace satloc::sim {

namespace {

/// Where the camera is at one end of the exposure, as the map from a point in the
/// mid-exposure frame to that end's frame: q = A x - c (c = 0 for the sky's directions).
struct ExposureEnd {
  Eigen::Matrix3d A;
  Eigen::Vector3d c;
  ExposureEnd(const ExposureMotion& m, double half) {
    const double angle = m.rotation.norm();
    const Eigen::Matrix3d R = angle > 0.0 ? Eigen::AngleAxisd(half * angle, m.rotation / angle).toRotationMatrix()
                                          : Eigen::Matrix3d::Identity();
    A = R.transpose();
    c = A * (half * m.translation);
  }
};

constexpr int kTile = 32;  ///< tiles of kTile x kTile pixels share their number of samples
/// Motion (px over the exposure) below which a tile is copied: a pixel that moves by L
/// gives L / 8 of its weight to each neighbour along the motion (its footprint becomes a
/// trapezoid 1 + L px long), at most 3 % here, under the sensor noise (1.2 DN) but at
/// the sharpest edges; a third of a frame's tiles (the sky and the far scene, moved by
/// the pitch and roll noise) are below it.
constexpr float kLeastMotion = 0.25f;

/// The displacements (dx, dy) of the pixels c0 .. c0 + count - 1 of row `r`: the
/// projections of the pixel's point (its sky direction where z <= 0) at the two ends of
/// the exposure, in float (1e-4 px here).
void row_displacement(const CameraModel& cam, const ExposureEnd& start, const ExposureEnd& end, int r, int c0,
                      int count, const float* z, float* dx, float* dy) {
  const float ifx = static_cast<float>(1.0 / cam.fx), fx = static_cast<float>(cam.fx), cx = static_cast<float>(cam.cx);
  const float fy = static_cast<float>(cam.fy);
  const float yn = static_cast<float>((r - cam.cy) / cam.fy);
  float a[2][3][2], c[2][3];
  for (int e = 0; e < 2; ++e) {
    const ExposureEnd& x = e == 0 ? start : end;
    for (int i = 0; i < 3; ++i) {
      // Row i of A: q_i = A(i,0) xn + A(i,1) yn + A(i,2), the yn terms folded in per row.
      a[e][i][0] = static_cast<float>(x.A(i, 0));
      a[e][i][1] = static_cast<float>(x.A(i, 2) + x.A(i, 1) * yn);
      c[e][i] = static_cast<float>(x.c(i));
    }
  }
  for (int k = 0; k < count; ++k) {
    const float xn = (static_cast<float>(c0 + k) - cx) * ifx;
    const bool ground = z[k] > 0.0f;
    const float zz = ground ? z[k] : 1.0f, keep = ground ? 1.0f : 0.0f;
    float u[2], v[2];
    for (int e = 0; e < 2; ++e) {
      const float qx = (a[e][0][0] * xn + a[e][0][1]) * zz - keep * c[e][0];
      const float qy = (a[e][1][0] * xn + a[e][1][1]) * zz - keep * c[e][1];
      const float qz = std::max((a[e][2][0] * xn + a[e][2][1]) * zz - keep * c[e][2], 1e-6f);
      const float inv = 1.0f / qz;
      u[e] = fx * qx * inv;
      v[e] = fy * qy * inv;
    }
    dx[k] = u[1] - u[0];
    dy[k] = v[1] - v[0];
  }
}

/// Buffers of one thread, at the size of a whole tile (edge tiles use their top-left part).
struct TileBuffers {
  cv::Mat dx, dy, mapx, mapy, sample;
  std::vector<uint16_t> acc;
  explicit TileBuffers(int channels)
      : dx(kTile, kTile, CV_32F), dy(kTile, kTile, CV_32F), mapx(kTile, kTile, CV_32F), mapy(kTile, kTile, CV_32F),
        sample(kTile, kTile, CV_8UC(channels)), acc(static_cast<size_t>(kTile) * kTile * channels) {}
};

/// One tile of the blurred image: the mean of `n` remaps of the image at evenly spaced
/// instants of the exposure (OpenCV's vectorized bilinear remap does the sampling).
void blur_tile(const cv::Mat& image, const cv::Rect& tile, int n, TileBuffers* b, cv::Mat* out) {
  const cv::Rect local(0, 0, tile.width, tile.height);
  cv::Mat mapx = b->mapx(local), mapy = b->mapy(local), sample = b->sample(local);
  const int channels = image.channels(), row_values = tile.width * channels;
  std::fill(b->acc.begin(), b->acc.end(), uint16_t{0});
  for (int i = 0; i < n; ++i) {
    const float a = static_cast<float>((i + 0.5) / n - 0.5);
    for (int r = 0; r < tile.height; ++r) {
      const float* ddx = b->dx.ptr<float>(r);
      const float* ddy = b->dy.ptr<float>(r);
      float* mx = mapx.ptr<float>(r);
      float* my = mapy.ptr<float>(r);
      const auto y = static_cast<float>(tile.y + r);
      for (int c = 0; c < tile.width; ++c) {
        mx[c] = static_cast<float>(tile.x + c) + a * ddx[c];
        my[c] = y + a * ddy[c];
      }
    }
    cv::remap(image, sample, mapx, mapy, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    for (int r = 0; r < tile.height; ++r) {
      const uint8_t* px = sample.ptr<uint8_t>(r);
      uint16_t* sum = b->acc.data() + static_cast<size_t>(r) * row_values;
      for (int k = 0; k < row_values; ++k) sum[k] = static_cast<uint16_t>(sum[k] + px[k]);
    }
  }
  // The mean, rounded: (sum + n / 2) / n by a float reciprocal (exact for sums < 2^16).
  const float inv = 1.0f / static_cast<float>(n);
  for (int r = 0; r < tile.height; ++r) {
    const uint16_t* sum = b->acc.data() + static_cast<size_t>(r) * row_values;
    uint8_t* dst = out->ptr<uint8_t>(tile.y + r) + tile.x * channels;
    for (int k = 0; k < row_values; ++k) dst[k] = static_cast<uint8_t>((static_cast<float>(sum[k]) + 0.5f * n) * inv);
  }
}

}  // namespace

cv::Mat motion_blur(const cv::Mat& image, const cv::Mat& depth, const CameraModel& camera,
                    const ExposureMotion& motion, int max_samples) {
  if (image.type() != CV_8UC3 && image.type() != CV_8UC1)
    throw std::invalid_argument("motion_blur: the image must be 8-bit with 1 or 3 channels");
  if (depth.type() != CV_32F || depth.size() != image.size())
    throw std::invalid_argument("motion_blur: the depth must be a float image of the image's size");
  if (image.rows < 2 || image.cols < 2) throw std::invalid_argument("motion_blur: the image must be at least 2 x 2");
  max_samples = std::clamp(max_samples, 2, 255);  // 255: the 16-bit sums of blur_tile() fit
  const ExposureEnd start(motion, -0.5), end(motion, 0.5);
  cv::Mat out(image.size(), image.type());
  const int tiles_x = (image.cols + kTile - 1) / kTile, tiles_y = (image.rows + kTile - 1) / kTile;
  cv::parallel_for_(cv::Range(0, tiles_x * tiles_y), [&](const cv::Range& range) {
    TileBuffers buffers(image.channels());
    cv::Mat &dx = buffers.dx, &dy = buffers.dy;
    for (int t = range.start; t < range.end; ++t) {
      const int x0 = (t % tiles_x) * kTile, y0 = (t / tiles_x) * kTile;
      const cv::Rect tile(x0, y0, std::min(kTile, image.cols - x0), std::min(kTile, image.rows - y0));
      // The tile's samples: at most 1 px apart along its longest motion, at least two; none
      // (a copy) where no pixel moves kLeastMotion.
      float longest2 = 0.0f;
      for (int r = 0; r < tile.height; ++r) {
        float* ddx = dx.ptr<float>(r);
        float* ddy = dy.ptr<float>(r);
        row_displacement(camera, start, end, y0 + r, x0, tile.width, depth.ptr<float>(y0 + r) + x0, ddx, ddy);
        for (int c = 0; c < tile.width; ++c) longest2 = std::max(longest2, ddx[c] * ddx[c] + ddy[c] * ddy[c]);
      }
      if (longest2 < kLeastMotion * kLeastMotion) {
        image(tile).copyTo(out(tile));
        continue;
      }
      const int n = std::clamp(static_cast<int>(std::ceil(std::sqrt(longest2))), 2, max_samples);
      blur_tile(image, tile, n, &buffers, &out);
    }
  });
  return out;
}

}  // namespace satloc::sim
