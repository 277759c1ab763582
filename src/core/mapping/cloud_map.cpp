#include "satloc/mapping/cloud_map.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace satloc::mapping {
namespace {

uint64_t tileKey(int64_t tx, int64_t ty) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(tx)) << 32) | static_cast<uint32_t>(ty);
}

int64_t floorDiv(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

// std::floor of a finite |g| < 2^62 without the libm call that std::floor is on plain x86-64.
int64_t floorToInt(double g) {
  const int64_t t = static_cast<int64_t>(g);  // towards zero
  return t - (g < static_cast<double>(t));
}

const cv::Vec3b kWhite(255, 255, 255);
// transient_radius_m reaches at most one tile (32 cells) into the neighbour tiles.
constexpr int kTransientMaxRadiusCells = 32;
constexpr float kRangeStep = 0.25f;  // m: a cluster's nearest range is kept in these steps

// The range in steps, rounded up (so that a step count within merge_range_m / kRangeStep is
// a range within it), without the libm call that std::ceil is on plain x86-64.
uint8_t rangeStep(float range) {
  const float steps = std::min(range / kRangeStep, 255.f);
  const int t = static_cast<int>(steps);
  return static_cast<uint8_t>(t + (static_cast<float>(t) < steps));
}

// (1 m / r)^power from r^2 (r at least 1 m), without a libm call for the usual powers.
float rangeWeight(float r2, float power) {
  r2 = std::max(r2, 1.0f);
  if (power == 0.f) return 1.0f;
  if (power == 2.f) return 1.0f / r2;
  if (power == 4.f) return 1.0f / (r2 * r2);
  return std::pow(r2, -0.5f * power);
}

void checkInputs(const stereo::PointCloud& cloud, const Eigen::Isometry3d& map_T_cloud,
                 const std::vector<uint32_t>* weights, const std::vector<uint8_t>* labels) {
  if (!map_T_cloud.matrix().allFinite()) throw MappingError("the map <- cloud pose is not finite");
  auto count = [&cloud](size_t n, const char* what) {
    if (n != cloud.size())
      throw MappingError("the cloud has " + std::to_string(cloud.size()) + " points but " + std::to_string(n) + " " + what);
  };
  if (!cloud.rgb.empty()) count(cloud.rgb.size(), "colours");
  if (weights != nullptr) count(weights->size(), "weights");
  if (labels != nullptr) count(labels->size(), "labels");
}

}  // namespace

void CloudMapParams::validate() const {
  if (!(cell_size > 0.0)) throw MappingError("cell_size must be > 0 m");
  if (!(z_tolerance > 0.0)) throw MappingError("z_tolerance must be > 0 m");
  if (max_clusters_per_cell < 1 || max_clusters_per_cell > 32)
    throw MappingError("max_clusters_per_cell must be in 1..32");
  if (max_clusters < 1 || max_clusters > size_t{2'000'000'000})
    throw MappingError("max_clusters must be in 1..2e9 (clusters are indexed by int32)");
  if (!(max_abs_coordinate_m > 0.0)) throw MappingError("max_abs_coordinate_m must be > 0 m");
  if (!(max_range_m >= 0.0)) throw MappingError("max_range_m must be >= 0 m (0 = no limit)");
  if (min_cluster_points < 1) throw MappingError("min_cluster_points must be >= 1");
  if (min_cluster_frames < 1) throw MappingError("min_cluster_frames must be >= 1");
  if (!(range_weight_power >= 0.0 && range_weight_power <= 8.0))
    throw MappingError("range_weight_power must be in [0, 8]");
  if (!(merge_range_m >= 0.0)) throw MappingError("merge_range_m must be >= 0 m (0 = no limit)");
  if (!(transient_height_m >= 0.0)) throw MappingError("transient_height_m must be >= 0 m");
  if (!(transient_radius_m >= 0.0 && transient_radius_m <= kTransientMaxRadiusCells * cell_size))
    throw MappingError("transient_radius_m must be in [0, 32 * cell_size] m (one tile)");
  if (!(point_spacing_m >= 0.0 && point_spacing_m <= cell_size))
    throw MappingError("point_spacing_m must be in [0, cell_size] m");
  // Cell indices must fit the tile key's 32-bit halves with room to spare.
  if (max_abs_coordinate_m / cell_size > 1e9)
    throw MappingError("max_abs_coordinate_m / cell_size must be <= 1e9 (cell indices are 32-bit)");
}

CloudMap::CloudMap(const CloudMapParams& params) : params_(params) { params_.validate(); }

CloudMap::Tile* CloudMap::tileAt(int64_t tx, int64_t ty, bool create) {
  const uint64_t key = tileKey(tx, ty);
  // Neighbouring tiles in x and y take different slots: 64 x 64 tiles map one to one.
  CacheEntry& slot = cache_[((static_cast<uint64_t>(tx) & 63) << 6 | (static_cast<uint64_t>(ty) & 63)) % kCacheSize];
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

// Offsets within the cell in 1/256ths, read back at the middle of their step.
uint8_t toFraction(double f) { return static_cast<uint8_t>(std::clamp(f * 256.0, 0.0, 255.0)); }
double fromFraction(uint8_t f) { return (f + 0.5) / 256.0; }
// Rounded without lround, a libm call per channel on the merge's hot path.
uint8_t toColour(double c) { return static_cast<uint8_t>(std::clamp(c, 0.0, 255.0) + 0.5); }

}  // namespace

void CloudMap::addBatch(PendingRun* runs, int n, InsertCounts* counts) {
  // Tiles are made for the whole batch while the map has room: at the max_clusters bound
  // a batch can leave one tile without clusters, which the export never visits.
  const bool create = stats_.clusters < params_.max_clusters;
  for (int j = 0; j < n; ++j) {
    PendingRun& r = runs[j];
    const int64_t tx = floorDiv(r.cx, kTileSide), ty = floorDiv(r.cy, kTileSide);
    r.local = static_cast<int>((r.cy - ty * kTileSide) * kTileSide + (r.cx - tx * kTileSide));
    r.tile = tileAt(tx, ty, create);
    if (r.tile != nullptr) __builtin_prefetch(&r.tile->first[r.local]);
  }
  for (int j = 0; j < n; ++j)  // (a far run in an occupied cell will not look at its clusters)
    if (runs[j].tile != nullptr && !runs[j].far && runs[j].tile->first[runs[j].local] >= 0)
      __builtin_prefetch(&cluster(runs[j].tile->first[runs[j].local]));
  for (int j = 0; j < n; ++j) add(runs[j], counts);
}

void CloudMap::add(const PendingRun& run, InsertCounts* counts) {
  const Eigen::Vector3d& mean = run.mean;
  const Eigen::Vector3d& rgb = run.rgb;
  const uint32_t n = run.n;
  Tile* tile = run.tile;
  const int local = run.local;
  if (tile == nullptr) {
    counts->dropped += n;
    return;
  }
  if (run.far && tile->first[local] >= 0) {  // beyond the merge range: only fills empty cells
    counts->far_dropped += n;
    return;
  }
  // The cluster nearest in z, if within tolerance (or the nearest at all if the cell is full).
  int32_t best = -1, n_in_cell = 0;
  float best_dz = 0.f;
  const float z = static_cast<float>(mean.z());
  for (int32_t i = tile->first[local]; i >= 0; i = cluster(i).next, ++n_in_cell) {
    const float dz = std::abs(cluster(i).z - z);
    if (best < 0 || dz < best_dz) best = i, best_dz = dz;
  }
  const bool cell_full = n_in_cell >= params_.max_clusters_per_cell;
  const uint16_t tag = static_cast<uint16_t>(stats_.frames);
  if (best >= 0 && (best_dz <= params_.z_tolerance || cell_full)) {
    Cluster& c = cluster(best);
    const double w = run.weight / (c.weight + run.weight);  // the weighted running mean's step
    c.weight += run.weight;
    c.count = static_cast<uint16_t>(std::min<uint32_t>(uint32_t{c.count} + n, 65535));
    c.ox = toFraction(fromFraction(c.ox) + (mean.x() - fromFraction(c.ox)) * w);
    c.oy = toFraction(fromFraction(c.oy) + (mean.y() - fromFraction(c.oy)) * w);
    c.z += static_cast<float>((mean.z() - c.z) * w);
    c.r = toColour(c.r + (rgb[0] - c.r) * w);
    c.g = toColour(c.g + (rgb[1] - c.g) * w);
    c.b = toColour(c.b + (rgb[2] - c.b) * w);
    if (c.last_frame != tag) c.last_frame = tag, c.frames = static_cast<uint8_t>(std::min(c.frames + 1, 255));
    if (c.frames >= params_.min_cluster_frames) {
      float& ground = tile->ground[blockOf(local)];
      ground = std::min(ground, c.z);
    }
    c.range_q = std::min(c.range_q, run.range_q);
    c.labels |= run.labels;
    counts->merged += n;
    return;
  }
  if (stats_.clusters >= params_.max_clusters) {
    counts->dropped += n;
    return;
  }
  if (n_in_cell == 0) ++stats_.cells;
  Cluster c{};
  c.z = z;
  c.next = tile->first[local];
  c.weight = run.weight;
  c.count = static_cast<uint16_t>(std::min<uint32_t>(n, 65535));
  c.ox = toFraction(mean.x()), c.oy = toFraction(mean.y());
  c.r = toColour(rgb[0]), c.g = toColour(rgb[1]), c.b = toColour(rgb[2]);
  c.frames = 1, c.last_frame = tag, c.range_q = run.range_q, c.labels = run.labels;
  tile->first[local] = newCluster(c);
  if (params_.min_cluster_frames <= 1) tile->ground[blockOf(local)] = std::min(tile->ground[blockOf(local)], c.z);
  ++stats_.clusters;
  ++counts->created;
  counts->merged += n - 1;
}

int32_t CloudMap::newCluster(const Cluster& c) {
  const size_t i = stats_.clusters;  // clusters are never removed, so the count is the next index
  if ((i >> kBlockBits) >= blocks_.size()) blocks_.emplace_back(new Cluster[size_t{1} << kBlockBits]);
  const int32_t index = static_cast<int32_t>(i);
  cluster(index) = c;
  return index;
}

MapPoint CloudMap::toPoint(const Cluster& c, uint64_t tile_key, int local) const {
  const int64_t tx = static_cast<int32_t>(tile_key >> 32), ty = static_cast<int32_t>(tile_key & 0xffffffffu);
  const double cx = tx * kTileSide + local % kTileSide + fromFraction(c.ox);
  const double cy = ty * kTileSide + local / kTileSide + fromFraction(c.oy);
  MapPoint m;
  m.xyz = Eigen::Vector3f(static_cast<float>(cx * params_.cell_size), static_cast<float>(cy * params_.cell_size), c.z);
  m.rgb = cv::Vec3b(c.r, c.g, c.b);
  m.count = c.count;
  m.frames = c.frames;
  m.min_range_m = c.range_q * kRangeStep;
  m.labels = c.labels;
  return m;
}

InsertCounts CloudMap::insert(const stereo::PointCloud& cloud, const Eigen::Isometry3d& map_T_cloud,
                              const std::vector<uint32_t>* weights, const std::vector<uint8_t>* labels) {
  checkInputs(cloud, map_T_cloud, weights, labels);
  InsertCounts counts;
  ++stats_.frames;
  size_t points_in = cloud.size();
  if (weights != nullptr) {
    points_in = 0;
    for (uint32_t w : *weights) points_in += w;
  }
  stats_.points_in += points_in;
  if (cloud.size() == 0) ++stats_.empty_frames;
  const Eigen::Affine3f T = map_T_cloud.cast<float>();
  const float limit = static_cast<float>(params_.max_abs_coordinate_m);
  auto squared = [](double r) { return r > 0.0 ? static_cast<float>(r * r) : std::numeric_limits<float>::infinity(); };
  const float range2 = squared(params_.max_range_m), merge2 = squared(params_.merge_range_m);
  const float power = static_cast<float>(params_.range_weight_power);
  const double tol = params_.z_tolerance;
  // Consecutive points of a stereo cloud are neighbouring pixels, which near the camera fall
  // in the same cell: a run of them within the z tolerance of its mean merges as one
  // weighted point, so the grid is looked up once per run rather than once per point. (A
  // hashed table of the frame's cells instead, to merge across image rows too, measured
  // slower on paper_2km: 57 against 31 ms of CPU a frame; it loses the runs' locality.)
  // The run's sums are weighted by the points' range weights; n counts its points.
  struct Run {
    int64_t cx = 0, cy = 0;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), rgb = Eigen::Vector3d::Zero();
    double weight = 0.0;
    float min_r2 = 0.f;
    uint32_t n = 0;
    uint8_t labels = 0;
  } run;
  std::array<PendingRun, kBatch> batch;
  int pending = 0;
  auto flush = [&]() {
    if (run.n == 0) return;
    const float r = std::sqrt(run.min_r2);
    batch[pending++] = PendingRun{run.cx, run.cy, run.sum / run.weight, run.rgb / run.weight, run.n,
                                  static_cast<float>(run.weight), rangeStep(r), run.labels, run.min_r2 > merge2,
                                  nullptr, 0};
    run.n = 0;
    if (pending == kBatch) addBatch(batch.data(), pending, &counts), pending = 0;
  };
  for (size_t i = 0; i < cloud.size(); ++i) {
    const cv::Point3f& q = cloud.xyz[i];
    const uint32_t n = weights != nullptr ? (*weights)[i] : 1;
    const Eigen::Vector3f p = T * Eigen::Vector3f(q.x, q.y, q.z);
    if (!p.allFinite() || p.cwiseAbs().maxCoeff() > limit) {
      counts.invalid += n;
      continue;
    }
    const float r2 = q.x * q.x + q.y * q.y + q.z * q.z;
    if (r2 > range2) {
      counts.out_of_range += n;
      continue;
    }
    // Divided in double, as every user of the grid does, so that points on a cell border
    // fall in the same cell for all of them.
    const double gx = p.x() / params_.cell_size, gy = p.y() / params_.cell_size;
    const int64_t cx = floorToInt(gx), cy = floorToInt(gy);
    const cv::Vec3b& c = cloud.rgb.empty() ? kWhite : cloud.rgb[i];
    const bool joins = run.n > 0 && cx == run.cx && cy == run.cy && std::abs(p.z() - run.sum.z() / run.weight) <= tol;
    if (!joins) {
      flush();
      run.cx = cx, run.cy = cy;
      run.sum.setZero(), run.rgb.setZero();
      run.weight = 0.0, run.min_r2 = r2, run.labels = 0;
    }
    const double w = n * static_cast<double>(rangeWeight(r2, power));
    run.sum += w * Eigen::Vector3d(gx - static_cast<double>(cx), gy - static_cast<double>(cy), p.z());
    run.rgb += w * Eigen::Vector3d(c[0], c[1], c[2]);
    run.weight += w;
    run.min_r2 = std::min(run.min_r2, r2);
    run.n += n;
    if (labels != nullptr) run.labels |= static_cast<uint8_t>(1u << std::min<uint8_t>((*labels)[i], 7));
  }
  flush();
  addBatch(batch.data(), pending, &counts);
  stats_.invalid += counts.invalid;
  stats_.dropped += counts.dropped;
  stats_.out_of_range += counts.out_of_range;
  stats_.far_dropped += counts.far_dropped;
  return counts;
}

uint32_t CloudMap::dropPassed(int32_t head, uint32_t keep, size_t* dropped) const {
  const float tol = static_cast<float>(params_.z_tolerance);
  uint32_t out = keep;
  int k = 0;
  for (int32_t u = head; u >= 0; u = cluster(u).next, ++k) {
    const Cluster& upper = cluster(u);
    if (!(keep >> k & 1u) || upper.frames >= params_.min_cluster_frames) continue;
    int j = 0;
    for (int32_t l = head; l >= 0; l = cluster(l).next, ++j) {
      const Cluster& lower = cluster(l);
      // Seen after: frame numbers mod 65536, compared as a signed difference.
      if ((keep >> j & 1u) && lower.z < upper.z - tol &&
          static_cast<int16_t>(static_cast<uint16_t>(lower.last_frame - upper.last_frame)) > 0) {
        out &= ~(1u << k);
        ++*dropped;
        break;
      }
    }
  }
  return out;
}

uint32_t CloudMap::exportMask(int32_t head, float ground_near, ExportStats* why) const {
  // Each filter in turn, applied only when a remaining cluster passes it.
  const float merge_q = params_.merge_range_m > 0.0 ? static_cast<float>(params_.merge_range_m) / kRangeStep
                                                    : std::numeric_limits<float>::infinity();
  auto filter = [&](uint32_t keep, auto passes, size_t* counter) {
    uint32_t pass = 0;
    int k = 0;
    for (int32_t i = head; i >= 0; i = cluster(i).next, ++k)
      if ((keep >> k & 1u) && passes(cluster(i))) pass |= 1u << k;
    if (pass == 0 || pass == keep) return keep;
    if (why != nullptr) *counter += static_cast<size_t>(__builtin_popcount(keep & ~pass));
    return pass;
  };
  size_t ignored = 0;
  auto counter = [&](size_t ExportStats::*field) { return why != nullptr ? &(why->*field) : &ignored; };
  uint32_t keep = 0;
  {
    // Floating transients first: they go even as the cell's last.
    const float floating = ground_near + static_cast<float>(params_.transient_height_m);
    int k = 0;
    for (int32_t i = head; i >= 0; i = cluster(i).next, ++k) {
      const Cluster& c = cluster(i);
      if (params_.drop_floating_transients && c.frames < params_.min_cluster_frames && c.range_q <= merge_q &&
          c.z > floating) {
        if (why != nullptr) ++why->transient_clusters;
      } else {
        keep |= 1u << k;
      }
    }
    if (keep == 0) {
      if (why != nullptr) ++why->transient_cells;
      return 0;
    }
  }
  keep = filter(keep, [&](const Cluster& c) { return c.range_q <= merge_q; }, counter(&ExportStats::far_clusters));
  if (params_.drop_passed_objects) keep = dropPassed(head, keep, counter(&ExportStats::passed_clusters));
  // Frames: below min_cluster_frames, a cluster is left out beside one seen in more frames,
  // so a car that one frame saw over the road loses to the road seen in two.
  uint32_t best_frames = 0;
  {
    int k = 0;
    for (int32_t i = head; i >= 0; i = cluster(i).next, ++k)
      if (keep >> k & 1u) best_frames = std::max<uint32_t>(best_frames, cluster(i).frames);
  }
  const uint32_t min_frames = std::min(params_.min_cluster_frames, best_frames);
  keep = filter(keep, [&](const Cluster& c) { return c.frames >= min_frames; }, counter(&ExportStats::few_frames_clusters));
  keep = filter(keep, [&](const Cluster& c) { return c.count >= params_.min_cluster_points; },
                counter(&ExportStats::few_points_clusters));
  return keep;
}

std::array<float, CloudMap::kBlocksPerSide * CloudMap::kBlocksPerSide> CloudMap::groundNear(int64_t tx,
                                                                                          int64_t ty) const {
  constexpr float kNone = std::numeric_limits<float>::infinity();
  std::array<float, kBlocksPerSide * kBlocksPerSide> out;
  out.fill(kNone);
  if (!params_.drop_floating_transients) return out;
  const double block_m = kBlockSide * params_.cell_size;
  const int r = static_cast<int>(std::ceil(params_.transient_radius_m / block_m - 1e-9));  // blocks, <= 8
  // The blocks of this tile and r around it, from the neighbour tiles.
  const int side = kBlocksPerSide + 2 * r;
  std::vector<float> window(static_cast<size_t>(side) * side, kNone);
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const Tile* t = findTile(tx + dx, ty + dy);
      if (t == nullptr) continue;
      for (int by = 0; by < kBlocksPerSide; ++by)
        for (int bx = 0; bx < kBlocksPerSide; ++bx) {
          const int wx = dx * kBlocksPerSide + bx + r, wy = dy * kBlocksPerSide + by + r;
          if (wx >= 0 && wx < side && wy >= 0 && wy < side)
            window[static_cast<size_t>(wy) * side + wx] = t->ground[by * kBlocksPerSide + bx];
        }
    }
  // The (2r + 1)^2 minimum, separably: over x into `rows`, then over y.
  std::vector<float> rows(static_cast<size_t>(side) * kBlocksPerSide, kNone);
  for (int wy = 0; wy < side; ++wy)
    for (int bx = 0; bx < kBlocksPerSide; ++bx)
      for (int wx = bx; wx <= bx + 2 * r; ++wx)
        rows[static_cast<size_t>(wy) * kBlocksPerSide + bx] =
            std::min(rows[static_cast<size_t>(wy) * kBlocksPerSide + bx], window[static_cast<size_t>(wy) * side + wx]);
  for (int by = 0; by < kBlocksPerSide; ++by)
    for (int bx = 0; bx < kBlocksPerSide; ++bx)
      for (int wy = by; wy <= by + 2 * r; ++wy)
        out[by * kBlocksPerSide + bx] = std::min(out[by * kBlocksPerSide + bx], rows[static_cast<size_t>(wy) * kBlocksPerSide + bx]);
  return out;
}

void CloudMap::forEachCell(const std::function<void(int64_t, int64_t, const MapPoint*, int)>& visit) const {
  std::vector<uint64_t> keys;  // sorted so that the export order is repeatable
  keys.reserve(tiles_.size());
  for (const auto& kv : tiles_) keys.push_back(kv.first);
  std::sort(keys.begin(), keys.end());
  std::vector<MapPoint> cell;
  for (uint64_t key : keys) {
    const Tile& tile = *tiles_.at(key);
    const int64_t tx = static_cast<int32_t>(key >> 32), ty = static_cast<int32_t>(key & 0xffffffffu);
    const auto ground = groundNear(tx, ty);
    for (int local = 0; local < kTileSide * kTileSide; ++local) {
      if (tile.first[local] < 0) continue;
      const uint32_t keep = exportMask(tile.first[local], ground[blockOf(local)], nullptr);
      if (keep == 0) continue;  // only floating transients
      cell.clear();
      int k = 0;
      for (int32_t i = tile.first[local]; i >= 0; i = cluster(i).next, ++k)
        if (keep >> k & 1u) cell.push_back(toPoint(cluster(i), key, local));
      visit(tx * kTileSide + local % kTileSide, ty * kTileSide + local / kTileSide, cell.data(),
            static_cast<int>(cell.size()));
    }
  }
}

void CloudMap::forEach(const std::function<void(const MapPoint&)>& visit) const {
  forEachCell([&visit](int64_t, int64_t, const MapPoint* c, int n) {
    for (int i = 0; i < n; ++i) visit(c[i]);
  });
}

ExportStats CloudMap::exportStats() const {
  ExportStats e;
  uint64_t last_tile = ~uint64_t{0};
  forEachCell([&](int64_t cx, int64_t cy, const MapPoint*, int n) {
    ++e.cells;
    e.clusters += n;
    const uint64_t tile = tileKey(floorDiv(cx, kTileSide), floorDiv(cy, kTileSide));
    if (tile != last_tile) ++e.tiles, last_tile = tile;
  });
  e.outlier_clusters = stats_.clusters - e.clusters;
  for (const auto& kv : tiles_) {
    const auto ground = groundNear(static_cast<int32_t>(kv.first >> 32), static_cast<int32_t>(kv.first & 0xffffffffu));
    for (int local = 0; local < kTileSide * kTileSide; ++local)
      if (kv.second->first[local] >= 0) exportMask(kv.second->first[local], ground[blockOf(local)], &e);
  }
  size_t kept_points = 0;
  forEach([&kept_points](const MapPoint& p) { kept_points += p.count; });
  size_t all_points = 0;
  for (const auto& kv : tiles_)
    for (int32_t head : kv.second->first)
      for (int32_t i = head; i >= 0; i = cluster(i).next) all_points += cluster(i).count;
  e.outlier_points = all_points - kept_points;
  return e;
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
  for (int32_t i = tile->first[local]; i >= 0; i = cluster(i).next)
    out.push_back(toPoint(cluster(i), tileKey(tx, ty), local));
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
