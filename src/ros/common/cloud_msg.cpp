#include "satloc/ros/cloud_msg.h"

#include <cstring>
#include <stdexcept>
#include <string>

namespace satloc {
namespace {

const sensor_msgs::PointField* findField(const sensor_msgs::PointCloud2& msg, const std::string& name) {
  for (const auto& f : msg.fields)
    if (f.name == name) return &f;
  return nullptr;
}

/// The byte offset of a float32 field in a point; throws if it is missing, of another type
/// or does not fit in point_step. `optional` fields that are absent or not float32 give -1.
long floatField(const sensor_msgs::PointCloud2& msg, const std::string& name, bool optional) {
  const sensor_msgs::PointField* f = findField(msg, name);
  if (f == nullptr || f->datatype != sensor_msgs::PointField::FLOAT32) {
    if (optional) return -1;
    throw std::runtime_error("has no float32 x, y and z fields");
  }
  if (uint64_t{f->offset} + sizeof(float) > msg.point_step) {
    throw std::runtime_error("has field '" + name + "' at byte " + std::to_string(f->offset) +
                             ", outside its point_step of " + std::to_string(msg.point_step) + " bytes");
  }
  return static_cast<long>(f->offset);
}

float floatAt(const uint8_t* p) {
  float v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}

}  // namespace

stereo::PointCloud fromPointCloud2(const sensor_msgs::PointCloud2& msg) {
  const long x = floatField(msg, "x", false), y = floatField(msg, "y", false), z = floatField(msg, "z", false);
  const long rgb = floatField(msg, "rgb", true);
  if (msg.is_bigendian) throw std::runtime_error("is big-endian; only little-endian clouds are read");
  // In 64 bits: the 32-bit products of the message's fields may wrap.
  if (msg.point_step == 0 || msg.data.size() < uint64_t{msg.row_step} * msg.height ||
      uint64_t{msg.point_step} * msg.width > msg.row_step) {
    throw std::runtime_error("has inconsistent sizes (data, row_step, point_step, width, height)");
  }
  stereo::PointCloud cloud;
  const size_t n = size_t{msg.width} * msg.height;
  if (n == 0) return cloud;  // not a loop over 2^32 empty rows
  cloud.xyz.reserve(n);
  cloud.rgb.reserve(n);
  for (uint32_t row = 0; row < msg.height; ++row) {
    const uint8_t* point = msg.data.data() + size_t{row} * msg.row_step;  // rows may be padded
    for (uint32_t col = 0; col < msg.width; ++col, point += msg.point_step) {
      cloud.xyz.emplace_back(floatAt(point + x), floatAt(point + y), floatAt(point + z));
      if (rgb >= 0) {
        uint32_t packed;  // PCL's convention: 0x00RRGGBB in the bytes of a float32
        std::memcpy(&packed, point + rgb, sizeof(packed));
        cloud.rgb.emplace_back((packed >> 16) & 0xff, (packed >> 8) & 0xff, packed & 0xff);
      } else {
        cloud.rgb.emplace_back(255, 255, 255);
      }
    }
  }
  return cloud;
}

}  // namespace satloc
