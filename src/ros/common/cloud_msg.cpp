#include "satloc/ros/cloud_msg.h"

#include <sensor_msgs/point_cloud2_iterator.h>

#include <cstring>
#include <memory>
#include <stdexcept>

namespace satloc {
namespace {

bool hasField(const sensor_msgs::PointCloud2& msg, const std::string& name) {
  for (const auto& f : msg.fields)
    if (f.name == name) return f.datatype == sensor_msgs::PointField::FLOAT32;
  return false;
}

}  // namespace

stereo::PointCloud fromPointCloud2(const sensor_msgs::PointCloud2& msg) {
  if (!hasField(msg, "x") || !hasField(msg, "y") || !hasField(msg, "z")) {
    throw std::runtime_error("has no float32 x, y and z fields");
  }
  if (msg.point_step == 0 || msg.data.size() < size_t{msg.row_step} * msg.height ||
      size_t{msg.point_step} * msg.width > msg.row_step) {
    throw std::runtime_error("has inconsistent sizes (data, row_step, point_step, width, height)");
  }
  stereo::PointCloud cloud;
  const size_t n = size_t{msg.width} * msg.height;
  cloud.xyz.reserve(n);
  cloud.rgb.reserve(n);
  sensor_msgs::PointCloud2ConstIterator<float> x(msg, "x"), y(msg, "y"), z(msg, "z");
  const bool colour = hasField(msg, "rgb");
  std::unique_ptr<sensor_msgs::PointCloud2ConstIterator<float>> rgb;
  if (colour) rgb = std::make_unique<sensor_msgs::PointCloud2ConstIterator<float>>(msg, "rgb");
  for (size_t i = 0; i < n; ++i, ++x, ++y, ++z) {
    cloud.xyz.emplace_back(*x, *y, *z);
    if (colour) {
      uint32_t packed;  // PCL's convention: 0x00RRGGBB in the bytes of a float32
      std::memcpy(&packed, &**rgb, sizeof(packed));
      cloud.rgb.emplace_back((packed >> 16) & 0xff, (packed >> 8) & 0xff, packed & 0xff);
      ++*rgb;
    } else {
      cloud.rgb.emplace_back(255, 255, 255);
    }
  }
  return cloud;
}

}  // namespace satloc
