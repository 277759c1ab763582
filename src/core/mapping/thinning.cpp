#include "satloc/mapping/thinning.h"

#include <cmath>
#include <string>

#include "satloc/mapping/cloud_map.h"

namespace satloc::mapping {

ThinnedCloud thinCloud(const stereo::PointCloud& cloud, double spacing) {
  ThinnedCloud out;
  thinCloud(cloud, spacing, &out);
  return out;
}

void thinCloud(const stereo::PointCloud& cloud, double spacing, ThinnedCloud* thinned) {
  if (!(spacing >= 0.0) || !std::isfinite(spacing)) throw MappingError("point_spacing_m must be finite and >= 0 m");
  if (!cloud.rgb.empty() && cloud.rgb.size() != cloud.xyz.size())
    throw MappingError("the cloud has " + std::to_string(cloud.xyz.size()) + " points but " +
                       std::to_string(cloud.rgb.size()) + " colours");
  ThinnedCloud& out = *thinned;
  out.input_points = cloud.size();
  out.cloud.xyz.clear(), out.cloud.rgb.clear(), out.weight.clear(), out.first.clear();
  const size_t n = cloud.size();
  const bool colour = !cloud.rgb.empty();
  out.cloud.xyz.reserve(n / 2), out.weight.reserve(n / 2), out.first.reserve(n / 2);
  if (colour) out.cloud.rgb.reserve(n / 2);
  const float s2 = static_cast<float>(spacing * spacing);
  // A run: its first point (the anchor), sums of positions relative to the anchor (within
  // the spacing of it, so float keeps their precision) and colours, and its length.
  cv::Point3f anchor;
  float sx = 0, sy = 0, sz = 0;
  uint32_t sr = 0, sg = 0, sb = 0, len = 0, start = 0;
  auto flush = [&]() {
    if (len == 0) return;
    const float k = 1.0f / static_cast<float>(len);
    out.cloud.xyz.emplace_back(static_cast<float>(anchor.x + sx * k), static_cast<float>(anchor.y + sy * k),
                               static_cast<float>(anchor.z + sz * k));
    if (colour)
      out.cloud.rgb.emplace_back(static_cast<uint8_t>(sr * k + 0.5f), static_cast<uint8_t>(sg * k + 0.5f),
                                 static_cast<uint8_t>(sb * k + 0.5f));  // (no integer division: it was the run's cost)
    out.weight.push_back(len);
    out.first.push_back(start);
    len = 0;
  };
  for (size_t i = 0; i < n; ++i) {
    const cv::Point3f& q = cloud.xyz[i];
    const bool finite = std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z);
    if (len > 0) {
      const float dx = q.x - anchor.x, dy = q.y - anchor.y, dz = q.z - anchor.z;
      if (!finite || !(dx * dx + dy * dy + dz * dz < s2)) flush();  // (always at spacing 0)
    }
    if (len == 0) {
      anchor = q;
      start = static_cast<uint32_t>(i);
      sx = sy = sz = 0.0f;
      sr = sg = sb = 0;
    }
    sx += q.x - anchor.x, sy += q.y - anchor.y, sz += q.z - anchor.z;
    if (colour) sr += cloud.rgb[i][0], sg += cloud.rgb[i][1], sb += cloud.rgb[i][2];
    ++len;
    if (!finite) flush();  // alone, as it came
  }
  flush();
}

}  // namespace satloc::mapping
