/**
 * @file features.h
 * @brief Bucketed corner features with a Sobel-patch descriptor, in the style of
 *        Geiger's StereoScan (libviso2), for the stereo visual odometry.
 */
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace satloc {
namespace odometry {

/** The corner detector. */
enum class Detector {
  kFast,      ///< FAST-9 corners: the default, ~5x cheaper than min-eigen with as little drift.
  kMinEigen,  ///< Local maxima of the smaller structure-tensor eigenvalue (Shi-Tomasi): also
              ///< finds smooth low-contrast grain, at ~25 ms per 1024x768 pair more.
};

/** Parameters of feature detection and bucketing. */
struct FeatureParams {
  Detector detector = Detector::kFast;  ///< Which corner detector.
  int fast_threshold = 10;        ///< FAST intensity threshold (grey levels).
  double min_eigen_threshold = 2e-5;  ///< Smallest accepted min-eigenvalue response (OpenCV's normalized units).
  int eigen_block_px = 5;         ///< Structure-tensor window of the min-eigen detector (px).
  int bucket_size_px = 32;        ///< Side of a square detection bucket (px).
  int bucket_max_features = 4;    ///< Strongest corners kept per bucket.
  int border_px = 12;             ///< Image border where no feature is detected (px).
};

/** Size of the descriptor in bytes: Sobel du and dv sampled at 16 offsets each. */
constexpr int kDescriptorBytes = 32;
using Descriptor = std::array<std::uint8_t, kDescriptorBytes>;

/** One corner of one image. */
struct Feature {
  float u = 0.f;            ///< Column (px).
  float v = 0.f;            ///< Row (px).
  float response = 0.f;     ///< Detector response (min-eigenvalue or FAST score).
  Descriptor descriptor{};  ///< Sobel-patch descriptor.
};

/**
 * @brief The features of one image with a grid index for window queries.
 *
 * The grid index answers "which features lie in this rectangle" in time proportional to
 * the features found, which keeps the circular matching linear in the feature count.
 */
class FeatureSet {
 public:
  FeatureSet() = default;

  /** Builds the set (and its grid index) from features of an image of the given size. */
  FeatureSet(std::vector<Feature> features, cv::Size image_size, int cell_px = 16);

  /** The features in detection order. */
  const std::vector<Feature>& features() const { return features_; }
  /** The number of features. */
  std::size_t size() const { return features_.size(); }
  /** The image size the features were detected on. */
  cv::Size image_size() const { return image_size_; }

  /**
   * @brief Index of the feature with the smallest descriptor distance inside a rectangle.
   * @param d     query descriptor.
   * @param u_min,u_max,v_min,v_max  inclusive window (px); clipped to the image.
   * @param max_distance  largest accepted SAD distance.
   * @return the index, or -1 when the window holds no feature within max_distance.
   */
  int best_match(const Descriptor& d, float u_min, float u_max, float v_min, float v_max,
                 int max_distance) const;

 private:
  std::vector<Feature> features_;
  cv::Size image_size_;
  int cell_px_ = 16;
  int cols_ = 0;
  int rows_ = 0;
  std::vector<int> cell_start_;  // CSR layout: features of cell c are cell_items_[start[c]..start[c+1])
  std::vector<int> cell_items_;
  // The features' positions and descriptors in cell_items_ order, so that a search reads
  // them contiguously instead of through the index.
  std::vector<cv::Point2f> cell_uv_;
  std::vector<Descriptor> cell_descriptors_;
};

/** Sum of absolute differences of two descriptors. */
int descriptor_distance(const Descriptor& a, const Descriptor& b);

/**
 * @brief Detects bucketed corners (FAST or min-eigenvalue) on an 8-bit grey image and
 *        describes them.
 * @throws std::invalid_argument if the image is not CV_8UC1 or is smaller than the border.
 */
FeatureSet detect_features(const cv::Mat& grey, const FeatureParams& params);

}  // namespace odometry
}  // namespace satloc
