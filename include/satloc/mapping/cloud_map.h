#pragma once
/// @file
/// The merged 3D map of a drive (Senlet & Elgammal 2011, §5; DESIGN §6): frame clouds are
/// placed in `map` by the map <- cloud pose and merged on an x-y grid. Each cell keeps
/// separate z clusters, so a trunk under a canopy stays two surfaces; a point within the
/// z tolerance of a cluster merges into it (running mean of position and colour, count).

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <unordered_map>
#include <vector>

#include "satloc/stereo/point_cloud.h"

namespace satloc::mapping {

/// A bad mapping input, parameter or file; what() names it.
class MappingError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// How clouds are merged (config/cloud_mapper.yaml).
struct CloudMapParams {
  double cell_size = 0.05;         ///< x-y cell side (m)
  double z_tolerance = 0.10;       ///< a point within this of a cluster's mean z merges into it (m)
  int max_clusters_per_cell = 8;   ///< beyond this, a point merges into its nearest cluster
  /// Memory bound: once this many clusters exist (16 bytes each, plus 4 KB per 32 x 32-cell
  /// tile), points that would open a new cluster are dropped and counted. The 2 km drive
  /// at 5 cm makes about 40 million; 50 million is about 0.8 GB.
  size_t max_clusters = 50'000'000;
  double max_abs_coordinate_m = 1e6;  ///< points farther from the map origin are invalid (m)
  /// Points farther than this from the cloud frame's origin (the camera for stereo/points2)
  /// are not merged (m; 0 = no limit). Stereo's height error grows with the range
  /// (about Z h sigma_d / (f B): 4 cm at 10 m for the BumbleBee2 at sigma_d 0.25 px).
  double max_range_m = 0.0;
  /// Export filter (forEach, the PLY / PCD files, map/cloud): a cluster of fewer points than
  /// this is left out when its cell has a cluster of at least this many; a cell's clusters
  /// are all kept when none reaches it, so no occupied cell is lost. 1 = keep every cluster.
  uint32_t min_cluster_points = 2;
  /// The callers' thinning of each frame cloud before insert() and the overlay's paste()
  /// (thinCloud(), mapping/thinning.h): consecutive points within this of their run's first
  /// point merge as one weighted point (m; 0 = off; at most cell_size).
  double point_spacing_m = 0.025;

  /// Throws MappingError naming the first bad field.
  void validate() const;
};

/// One merged cluster: mean position (m, map) and colour (R, G, B), and its point count.
struct MapPoint {
  Eigen::Vector3f xyz = Eigen::Vector3f::Zero();
  cv::Vec3b rgb{0, 0, 0};
  uint32_t count = 0;
};

/// What one insert() did with its points.
struct InsertCounts {
  size_t merged = 0;    ///< joined an existing cluster
  size_t created = 0;   ///< opened a new cluster
  size_t invalid = 0;   ///< NaN, infinite or beyond max_abs_coordinate_m: skipped
  size_t dropped = 0;   ///< would have opened a cluster beyond max_clusters: skipped
  size_t out_of_range = 0;  ///< beyond max_range_m from the cloud frame's origin: skipped
};

/// Totals over every insert() since construction or clear().
struct CloudMapStats {
  size_t frames = 0;        ///< insert() calls
  size_t empty_frames = 0;  ///< of which had no point
  size_t points_in = 0;     ///< points offered, valid or not
  size_t invalid = 0;
  size_t dropped = 0;
  size_t out_of_range = 0;
  size_t cells = 0;         ///< occupied x-y cells
  size_t clusters = 0;      ///< z clusters over all cells (points of the merged cloud)
};

/// What the export filter (CloudMapParams::min_cluster_points) keeps: exportStats().
struct ExportStats {
  size_t cells = 0;            ///< occupied cells (all of the map's: the filter keeps every cell)
  size_t clusters = 0;         ///< clusters exported
  size_t outlier_clusters = 0; ///< left out: lighter than min_cluster_points beside a heavier one
  size_t outlier_points = 0;   ///< the points of those clusters
  size_t tiles = 0;            ///< tiles with an exported cluster
};

/// The x-y grid of z clusters. Cells are stored in 32 x 32 tiles created on demand, so the
/// memory follows the driven corridor, not the map's bounding box.
class CloudMap {
 public:
  /// Cells per tile side: a tile is kTileSide x kTileSide cells.
  static constexpr int kTileSide = 32;

  /// Throws MappingError on bad parameters.
  explicit CloudMap(const CloudMapParams& params = CloudMapParams());

  /// Merges `cloud` (any frame; max_range_m is measured from its origin) placed by
  /// `map_T_cloud`. `weights`, if given, has one per point: the number of points it stands
  /// for (a thinned cloud's runs, thinCloud()); counts and statistics are in those points.
  /// Non-finite and out-of-range points are skipped and counted; an empty cloud only counts.
  /// Throws MappingError on a non-finite pose or a weight count that differs from the points'.
  InsertCounts insert(const stereo::PointCloud& cloud, const Eigen::Isometry3d& map_T_cloud,
                      const std::vector<uint32_t>* weights = nullptr);

  /// Calls `visit` once per exported cluster (the export filter applied), tile by tile in
  /// a repeatable order, cells in row-major order within a tile.
  void forEach(const std::function<void(const MapPoint&)>& visit) const;

  /// Calls `visit(cx, cy, clusters, n)` once per occupied cell with its exported clusters,
  /// in forEach's order; (cx, cy) is the cell index: x in [cx, cx + 1) * cell_size.
  void forEachCell(const std::function<void(int64_t, int64_t, const MapPoint*, int)>& visit) const;

  /// The export filter's counts (one pass over the map).
  ExportStats exportStats() const;

  /// Every exported cluster (copies; prefer forEach for large maps).
  std::vector<MapPoint> points() const;

  /// Every cluster of the cell holding map point (x, y), the export filter not applied,
  /// lowest z first.
  std::vector<MapPoint> cell(double x, double y) const;

  const CloudMapStats& stats() const { return stats_; }
  const CloudMapParams& params() const { return params_; }
  /// Bytes held by the tiles and clusters (approximate: excludes the hash table's nodes).
  size_t memoryBytes() const;
  void clear();

 private:

  // 16 bytes, so that a 2 km drive's ~40 million clusters take ~0.65 GB: the position within
  // its cell in 1/256ths of the cell (0.2 mm at 5 cm), z as float, the colour in 8 bits, the
  // count saturating at 65535 (a weight that large no longer moves the means). The cell
  // index is not stored: clusters are reached from their cell's list.
  struct Cluster {
    float z;
    int32_t next;           // next cluster of the same cell in the arena, -1 = none
    uint16_t count;
    uint8_t ox, oy;         // x, y offset within the cell
    uint8_t r, g, b;
    uint8_t unused;
  };
  static_assert(sizeof(Cluster) == 16, "Cluster is meant to pack into 16 bytes");
  struct Tile {
    std::array<int32_t, kTileSide * kTileSide> first;  // first cluster of each cell, -1 = empty
    Tile() { first.fill(-1); }
  };
  // Clusters live in one arena of fixed 1M-cluster blocks (16 MB), indexed by a global
  // int32: no per-tile vectors, so no reallocation copies and no heap fragmentation, which
  // had the 2 km drive's resident memory at twice its clusters' size.
  static constexpr int kBlockBits = 20;  // 16 MB blocks
  Cluster& cluster(int32_t i) { return blocks_[static_cast<size_t>(i) >> kBlockBits][i & ((1 << kBlockBits) - 1)]; }
  const Cluster& cluster(int32_t i) const {
    return blocks_[static_cast<size_t>(i) >> kBlockBits][i & ((1 << kBlockBits) - 1)];
  }
  int32_t newCluster(const Cluster& c);
  Tile* tileAt(int64_t tx, int64_t ty, bool create);
  const Tile* findTile(int64_t tx, int64_t ty) const;
  MapPoint toPoint(const Cluster& c, uint64_t tile_key, int local) const;
  /// A run of a frame's points in one cell waiting in insert()'s batch: `n` points of cell
  /// (cx, cy), of mean `mean` (x, y offset within the cell in cells, z in m) and mean colour.
  struct PendingRun {
    int64_t cx, cy;
    Eigen::Vector3d mean, rgb;
    uint32_t n;
    Tile* tile;
    int local;
  };
  static constexpr int kBatch = 32;
  /// Merges each run as one weighted point. Its cells' lists are prefetched first, since
  /// a frame's far points reach a new cell each, whose list is rarely in the cache.
  void addBatch(PendingRun* runs, int n, InsertCounts* counts);
  void add(const PendingRun& run, InsertCounts* counts);

  CloudMapParams params_;
  CloudMapStats stats_;
  std::unordered_map<uint64_t, std::unique_ptr<Tile>> tiles_;
  std::vector<std::unique_ptr<Cluster[]>> blocks_;
  // A direct-mapped cache of tile pointers in front of the hash table: the points of a
  // frame fall in a few dozen tiles, and a hash lookup per point dominated the merge time.
  static constexpr size_t kCacheSize = 256;
  struct CacheEntry {
    uint64_t key = 0;
    Tile* tile = nullptr;
  };
  std::array<CacheEntry, kCacheSize> cache_{};
};

}  // namespace satloc::mapping
