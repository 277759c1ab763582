#include "satloc/mapping/cloud_map.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace satloc::mapping {
namespace {

uint64_t tileKey(int64_t tx, int64_t ty) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(tx)) << 32) | static_cast<uint32_t>(ty);
}

int64_t floorDiv(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

}  // namespace

void CloudMapParams::validate() const {
  if (!(cell_size > 0.0)) throw MappingError("cell_size must be > 0 m");
  if (!(z_tolerance > 0.0)) throw MappingError("z_tolerance must be > 0 m");
  if (max_clusters_per_cell < 1) throw MappingError("max_clusters_per_cell must be >= 1");
  if (max_clusters < 1 || max_clusters > size_t{2'000'000'000})
    throw MappingError("max_clusters must be in 1..2e9 (clusters are indexed by int32)");
  if (!(max_abs_coordinate_m > 0.0)) throw MappingError("max_abs_coordinate_m must be > 0 m");
  // Cell indices must fit the tile key's 32-bit halves with room to spare.
  if (max_abs_coordinate_m / cell_size > 1e9)
    throw MappingError("max_abs_coordinate_m / cell_size must be <= 1e9 (cell indices are 32-bit)");
}

CloudMap::CloudMap(const CloudMapParams& params) : params_(params) { params_.validate(); }

CloudMap::Tile* CloudMap::tileAt(int64_t tx, int64_t ty, bool create) {
  const uint64_t key = tileKey(tx, ty);
  CacheEntry& slot = cache_[(static_cast<uint64_t>(tx) * 31 + static_cast<uint64_t>(ty)) % kCacheSize];
  if (slot.tile != nullptr && slot.key == key) return slot.tile;
  auto it = tiles_.find(key);
  if (it == tiles_.end()) {
    if (!create) return nullptr;
    it = tiles_.emplace(key, std::make_unique<Tile>()).first;
  }
  slot = {key, it->second.get()};
  return slot.tile;
}

const CloudMap::Tile* CloudMap::findTile(int64_t tx, int64_t ty) const {
  const auto it = tiles_.find(tileKey(tx, ty));
  return it == tiles_.end() ? nullptr : it->second.get();
}

namespace {

uint16_t toFraction(double f) { return static_cast<uint16_t>(std::clamp(f * 65536.0, 0.0, 65535.0)); }
uint16_t toColour(double c) { return static_cast<uint16_t>(std::clamp(c * 256.0, 0.0, 65535.0)); }

}  // namespace

void CloudMap::add(const Eigen::Vector3f& p, const cv::Vec3b& rgb, InsertCounts* counts) {
  const double gx = p.x() / params_.cell_size, gy = p.y() / params_.cell_size;
  const int64_t cx = static_cast<int64_t>(std::floor(gx)), cy = static_cast<int64_t>(std::floor(gy));
  const int64_t tx = floorDiv(cx, kTileSide), ty = floorDiv(cy, kTileSide);
  const int local = static_cast<int>((cy - ty * kTileSide) * kTileSide + (cx - tx * kTileSide));
  Tile* tile = tileAt(tx, ty, stats_.clusters < params_.max_clusters);
  if (tile == nullptr) {
    ++counts->dropped;
    return;
  }
  // The cluster nearest in z, if within tolerance (or the nearest at all if the cell is full).
  int32_t best = -1, n_in_cell = 0;
  float best_dz = 0.f;
  for (int32_t i = tile->first[local]; i >= 0; i = cluster(i).next, ++n_in_cell) {
    const float dz = std::abs(cluster(i).z - p.z());
    if (best < 0 || dz < best_dz) best = i, best_dz = dz;
  }
  const double fx = gx - cx, fy = gy - cy;
  const bool cell_full = n_in_cell >= params_.max_clusters_per_cell;
  if (best >= 0 && (best_dz <= params_.z_tolerance || cell_full)) {
    Cluster& c = cluster(best);
    c.count += 1;
    const double w = 1.0 / c.count;
    c.ox = toFraction((c.ox / 65536.0) + (fx - c.ox / 65536.0) * w);
    c.oy = toFraction((c.oy / 65536.0) + (fy - c.oy / 65536.0) * w);
    c.z += static_cast<float>((p.z() - c.z) * w);
    c.r = toColour(c.r / 256.0 + (rgb[0] - c.r / 256.0) * w);
    c.g = toColour(c.g / 256.0 + (rgb[1] - c.g / 256.0) * w);
    c.b = toColour(c.b / 256.0 + (rgb[2] - c.b / 256.0) * w);
    ++counts->merged;
    return;
  }
  if (stats_.clusters >= params_.max_clusters) {
    ++counts->dropped;
    return;
  }
  if (n_in_cell == 0) ++stats_.cells;
  tile->first[local] = newCluster({toFraction(fx), toFraction(fy), p.z(), toColour(rgb[0]), toColour(rgb[1]),
                                   toColour(rgb[2]), static_cast<uint16_t>(local), 1u, tile->first[local]});
  ++stats_.clusters;
  ++counts->created;
}

int32_t CloudMap::newCluster(const Cluster& c) {
  const size_t i = stats_.clusters;  // clusters are never removed, so the count is the next index
  if ((i >> kBlockBits) >= blocks_.size()) blocks_.emplace_back(new Cluster[size_t{1} << kBlockBits]);
  const int32_t index = static_cast<int32_t>(i);
  cluster(index) = c;
  return index;
}

MapPoint CloudMap::toPoint(const Cluster& c, uint64_t tile_key) const {
  const int64_t tx = static_cast<int32_t>(tile_key >> 32), ty = static_cast<int32_t>(tile_key & 0xffffffffu);
  const double cx = tx * kTileSide + c.cell % kTileSide + (c.ox + 0.5) / 65536.0;
  const double cy = ty * kTileSide + c.cell / kTileSide + (c.oy + 0.5) / 65536.0;
  MapPoint m;
  m.xyz = Eigen::Vector3f(static_cast<float>(cx * params_.cell_size), static_cast<float>(cy * params_.cell_size), c.z);
  m.rgb = cv::Vec3b(cv::saturate_cast<uchar>(c.r / 256.0), cv::saturate_cast<uchar>(c.g / 256.0),
                    cv::saturate_cast<uchar>(c.b / 256.0));
  m.count = c.count;
  return m;
}

InsertCounts CloudMap::insert(const stereo::PointCloud& cloud, const Eigen::Isometry3d& map_T_cloud) {
  if (!map_T_cloud.matrix().allFinite()) throw MappingError("the map <- cloud pose is not finite");
  if (cloud.rgb.size() != cloud.xyz.size() && !cloud.rgb.empty())
    throw MappingError("the cloud has " + std::to_string(cloud.xyz.size()) + " points but " +
                       std::to_string(cloud.rgb.size()) + " colours");
  InsertCounts counts;
  ++stats_.frames;
  stats_.points_in += cloud.size();
  if (cloud.size() == 0) ++stats_.empty_frames;
  const Eigen::Affine3f T = map_T_cloud.cast<float>();
  const float limit = static_cast<float>(params_.max_abs_coordinate_m);
  const cv::Vec3b white(255, 255, 255);
  for (size_t i = 0; i < cloud.size(); ++i) {
    const cv::Point3f& q = cloud.xyz[i];
    const Eigen::Vector3f p = T * Eigen::Vector3f(q.x, q.y, q.z);
    if (!p.allFinite() || p.cwiseAbs().maxCoeff() > limit) {
      ++counts.invalid;
      continue;
    }
    add(p, cloud.rgb.empty() ? white : cloud.rgb[i], &counts);
  }
  stats_.invalid += counts.invalid;
  stats_.dropped += counts.dropped;
  return counts;
}

void CloudMap::forEach(const std::function<void(const MapPoint&)>& visit) const {
  std::vector<uint64_t> keys;  // sorted so that the export order is repeatable
  keys.reserve(tiles_.size());
  for (const auto& kv : tiles_) keys.push_back(kv.first);
  std::sort(keys.begin(), keys.end());
  for (uint64_t key : keys) {
    const Tile& tile = *tiles_.at(key);
    for (int32_t head : tile.first)
      for (int32_t i = head; i >= 0; i = cluster(i).next) visit(toPoint(cluster(i), key));
  }
}

std::vector<MapPoint> CloudMap::points() const {
  std::vector<MapPoint> out;
  out.reserve(stats_.clusters);
  forEach([&out](const MapPoint& m) { out.push_back(m); });
  return out;
}

std::vector<MapPoint> CloudMap::cell(double x, double y) const {
  const int64_t cx = static_cast<int64_t>(std::floor(x / params_.cell_size));
  const int64_t cy = static_cast<int64_t>(std::floor(y / params_.cell_size));
  const int64_t tx = floorDiv(cx, kTileSide), ty = floorDiv(cy, kTileSide);
  std::vector<MapPoint> out;
  const Tile* tile = findTile(tx, ty);
  if (tile == nullptr) return out;
  const int local = static_cast<int>((cy - ty * kTileSide) * kTileSide + (cx - tx * kTileSide));
  for (int32_t i = tile->first[local]; i >= 0; i = cluster(i).next) out.push_back(toPoint(cluster(i), tileKey(tx, ty)));
  std::sort(out.begin(), out.end(), [](const MapPoint& a, const MapPoint& b) { return a.xyz.z() < b.xyz.z(); });
  return out;
}

size_t CloudMap::memoryBytes() const {
  return tiles_.size() * sizeof(Tile) + blocks_.size() * (size_t{1} << kBlockBits) * sizeof(Cluster);
}

void CloudMap::clear() {
  tiles_.clear();
  blocks_.clear();
  cache_.fill(CacheEntry());
  stats_ = CloudMapStats();
}

}  // namespace satloc::mapping
