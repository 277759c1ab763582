#pragma once
/// @file
/// How the C++ fuzzing harnesses (test/fuzz/fuzz_*.cpp) turn libFuzzer's bytes into the
/// inputs of satloc's parsers, shared with the regression gtest
/// (test/ros/test_fuzz_regressions.cpp) so that a saved crash input replays exactly.
///
/// - map_bundle: map.yaml, then the satellite image, then the road image, separated by
///   kFileSeparator (missing parts: no such file). The YAML names satellite.png, road.png.
/// - cloud_msg: a PointCloud2 header (fields, sizes) in little-endian bytes, then its data.
/// - image_msg: the node (stereo_depth or visual_odometry), an Image header, then its data.

#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/image_encodings.h>

#include <opencv2/core.hpp>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "satloc/ros/cloud_msg.h"
#include "satloc/ros/image_msg.h"

namespace satloc::fuzz {

/// The map_bundle harness's max_image_side: lower than the default (20000) so that one
/// input costs at most about 200 MB; the limit is checked by the same code.
constexpr int kMapBundleMaxSide = 4096;

inline const std::string kFileSeparator = "\n#--satloc-fuzz-file--#\n";

/// Reads little-endian integers from the front of the input; zeros once it runs out.
class ByteReader {
 public:
  ByteReader(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  uint8_t u8() { return pos_ < size_ ? data_[pos_++] : 0; }
  uint32_t u32() {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t{u8()} << (8 * i);
    return v;
  }
  std::vector<uint8_t> rest() { return {data_ + std::min(pos_, size_), data_ + size_}; }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
};

/// Writes map.yaml, satellite.png and road.png of one input into `dir` (which must exist).
inline void writeBundleFiles(const std::filesystem::path& dir, const uint8_t* data, size_t size) {
  const std::string all(reinterpret_cast<const char*>(data), size);
  const char* names[] = {"map.yaml", "satellite.png", "road.png"};
  size_t start = 0;
  for (const char* name : names) {
    const std::filesystem::path file = dir / name;
    if (start > all.size()) {
      std::filesystem::remove(file);
      continue;
    }
    size_t end = all.find(kFileSeparator, start);
    if (end == std::string::npos) end = all.size();
    std::ofstream(file, std::ios::binary | std::ios::trunc) << all.substr(start, end - start);
    start = end == all.size() ? all.size() + 1 : end + kFileSeparator.size();
  }
}

inline sensor_msgs::PointCloud2 cloudFromBytes(const uint8_t* data, size_t size) {
  static const char* names[] = {"x", "y", "z", "rgb", "intensity", ""};
  ByteReader in(data, size);
  sensor_msgs::PointCloud2 msg;
  const int fields = in.u8() % 8;
  for (int i = 0; i < fields; ++i) {
    sensor_msgs::PointField f;
    f.name = names[in.u8() % 6];
    f.offset = in.u32();
    f.datatype = in.u8();
    f.count = in.u32();
    msg.fields.push_back(f);
  }
  msg.width = in.u32();
  msg.height = in.u32();
  msg.point_step = in.u32();
  msg.row_step = in.u32();
  msg.is_bigendian = in.u8() & 1;
  msg.is_dense = in.u8() & 1;
  msg.data = in.rest();
  return msg;
}

/// Which node's checks an image_msg input goes through.
enum class ImageNode { kStereoDepth, kVisualOdometry };

inline sensor_msgs::Image imageFromBytes(const uint8_t* data, size_t size, ImageNode* node) {
  namespace enc = sensor_msgs::image_encodings;
  static const std::vector<std::string> encodings = {
      enc::MONO8, enc::RGB8,   enc::BGR8,        enc::BGRA8,  enc::RGBA8, enc::MONO16,
      enc::TYPE_16UC1, enc::TYPE_32FC1, enc::BAYER_RGGB8, enc::YUV422, enc::TYPE_8UC3, ""};
  ByteReader in(data, size);
  sensor_msgs::Image msg;
  *node = (in.u8() & 1) ? ImageNode::kVisualOdometry : ImageNode::kStereoDepth;
  const uint8_t e = in.u8();
  if (e < 128) {
    msg.encoding = encodings[e % encodings.size()];
  } else {  // any other string
    for (int i = 0; i < e % 16; ++i) msg.encoding.push_back(static_cast<char>(in.u8()));
  }
  msg.width = in.u32();
  msg.height = in.u32();
  msg.step = in.u32();
  msg.is_bigendian = in.u8() & 1;
  msg.data = in.rest();
  return msg;
}

/// What stereo_depth or visual_odometry does with an image before the core: check and
/// convert it; then every pixel is read once (so that a bad view of the data shows).
/// @throws ImageMsgError, the nodes' "skip this image" answer.
inline double convertImage(const sensor_msgs::ImageConstPtr& msg, ImageNode node) {
  namespace enc = sensor_msgs::image_encodings;
  const cv::Mat image =
      node == ImageNode::kStereoDepth
          ? imageToCv(msg, kStereoDepthEncodings, msg->encoding == enc::MONO8 ? enc::MONO8 : enc::BGR8)
          : imageToCv(msg, kVisualOdometryEncodings, enc::MONO8);
  return cv::sum(image)[0];
}

/// What topview_builder and cloud_mapper do with a cloud: convert it, then read every point.
/// @throws std::runtime_error, their "skip this cloud" answer.
inline double convertCloud(const sensor_msgs::PointCloud2& msg) {
  const stereo::PointCloud cloud = fromPointCloud2(msg);
  double sum = 0.0;
  for (size_t i = 0; i < cloud.size(); ++i) sum += cloud.xyz[i].x + cloud.rgb[i][0];
  return sum;
}

}  // namespace satloc::fuzz
