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
#include <limits>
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
  int max_clusters_per_cell = 8;   ///< beyond this, a point merges into its nearest cluster (at most 32)
  /// Memory bound: once this many clusters exist (24 bytes each, plus 4.25 KB per 32 x 32-cell
  /// tile), points that would open a new cluster are dropped and counted. 50 million is
  /// about 1.2 GB.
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
  /// Inverse-variance weighting of a cluster's mean: a point at range r from the cloud
  /// frame's origin weighs (1 m / r)^range_weight_power (r at least 1 m). Stereo's height
  /// error of a ground point grows about linearly with the range (depth error ~ r^2 times
  /// the height over r), so 2 weighs by the inverse height variance; 0 = every point alike.
  double range_weight_power = 2.0;
  /// Max merge range (m; 0 = none): a point farther than this from the cloud frame's origin
  /// only opens a cell that no cluster covers yet; in an occupied cell it is dropped, without
  /// looking at the cell's clusters, and counted. At export a cluster measured only beyond
  /// it is left out when its cell has one measured within it (so no cell is lost).
  double merge_range_m = 15.0;
  /// Export filter: a cluster seen in fewer frames (insert() calls) than this is left out
  /// when its cell has a cluster seen in more frames than it (a passing car's rear, which
  /// one frame sees over a cell of road that the next frames see). 1 = off. Frames are
  /// counted per cluster, saturating at 255.
  uint32_t min_cluster_frames = 3;
  /// Export filter: a cluster seen in fewer than min_cluster_frames frames is left out when
  /// a lower cluster of its cell (by more than z_tolerance) was seen after the last frame
  /// that saw it: later frames saw the surface under it but no longer it (the road under a
  /// car that drove on). Static structure seen in as many frames stays.
  bool drop_passed_objects = true;
  /// Export filter: a cluster seen in fewer than min_cluster_frames frames, measured within
  /// merge_range_m, is left out when it stands more than transient_height_m above the ground
  /// near it: the lowest cluster seen in at least min_cluster_frames frames within about
  /// transient_radius_m. It is left out even as its cell's only cluster: a car over road
  /// that no frame saw (one alongside, or oncoming, hides its lane until it is out of view).
  /// Static structure that near is seen in more frames, and stays.
  bool drop_floating_transients = true;
  double transient_height_m = 0.5;  ///< m above the ground near it
  double transient_radius_m = 0.5;  ///< m; the ground is looked for in 0.2 m blocks out to this (at most 1.6)
  /// The callers' thinning of each frame cloud before insert() and the overlay's paste()
  /// (thinCloud(), mapping/thinning.h): consecutive points within this of their run's first
  /// point merge as one weighted point (m; 0 = off; at most cell_size).
  double point_spacing_m = 0.025;

  /// Throws MappingError naming the first bad field.
  void validate() const;
};

/// One merged cluster: mean position (m, map) and colour (R, G, B), and its point count;
/// from a CloudMap also its support (the files keep only position, colour and count).
struct MapPoint {
  Eigen::Vector3f xyz = Eigen::Vector3f::Zero();
  cv::Vec3b rgb{0, 0, 0};
  uint32_t count = 0;
  uint8_t frames = 0;        ///< frames that added to it (saturating at 255)
  float min_range_m = 0.f;   ///< range of its nearest measurement from the cloud origin (m, to 0.25 m, at most 63.75)
  uint8_t labels = 0;        ///< bit k set: a point of label k (0..7, insert()'s labels) merged into it
};

/// What one insert() did with its points.
struct InsertCounts {
  size_t merged = 0;    ///< joined an existing cluster
  size_t created = 0;   ///< opened a new cluster
  size_t invalid = 0;   ///< NaN, infinite or beyond max_abs_coordinate_m: skipped
  size_t dropped = 0;   ///< would have opened a cluster beyond max_clusters: skipped
  size_t out_of_range = 0;  ///< beyond max_range_m from the cloud frame's origin: skipped
  size_t far_dropped = 0;   ///< beyond merge_range_m, in a cell already occupied: skipped
};

/// Totals over every insert() since construction or clear().
struct CloudMapStats {
  size_t frames = 0;        ///< insert() calls
  size_t empty_frames = 0;  ///< of which had no point
  size_t points_in = 0;     ///< points offered, valid or not
  size_t invalid = 0;
  size_t dropped = 0;
  size_t out_of_range = 0;
  size_t far_dropped = 0;
  size_t cells = 0;         ///< occupied x-y cells
  size_t clusters = 0;      ///< z clusters over all cells (points of the merged cloud)
};

/// What the export filters keep: exportStats(). Floating transients go first
/// (drop_floating_transients), even a cell's last. Then in each cell the filters apply in
/// turn to the clusters left, each only when one of them passes it: measured within merge_range_m, not
/// a passed object (drop_passed_objects; the lowest never is), seen in min(
/// min_cluster_frames, the most frames of the cell's) frames, then min_cluster_points
/// points. So no cell is lost but to the transients.
struct ExportStats {
  size_t cells = 0;            ///< exported cells: the occupied cells less transient_cells
  size_t clusters = 0;         ///< clusters exported
  size_t outlier_clusters = 0; ///< left out, by any filter
  size_t outlier_points = 0;   ///< the points of those clusters
  size_t far_clusters = 0;     ///< of which left out as measured only beyond merge_range_m
  size_t few_frames_clusters = 0;  ///< of which as seen in fewer than min_cluster_frames frames
  size_t passed_clusters = 0;      ///< of which as a passed object (drop_passed_objects)
  size_t few_points_clusters = 0;  ///< of which as lighter than min_cluster_points
  size_t transient_clusters = 0;   ///< of which as floating transients (drop_floating_transients), counted first
  size_t transient_cells = 0;      ///< occupied cells that held only floating transients (not exported)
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

  /// Merges `cloud` (any frame; ranges are measured from its origin) placed by
  /// `map_T_cloud`. `weights`, if given, has one per point: the number of points it stands
  /// for (a thinned cloud's runs, thinCloud()); counts and statistics are in those points.
  /// `labels`, if given, has one per point (0..7 recorded, higher as 7; for diagnostics).
  /// Non-finite and out-of-range points are skipped and counted; an empty cloud only counts.
  /// Throws MappingError on a non-finite pose or a weight or label count that differs from
  /// the points'.
  InsertCounts insert(const stereo::PointCloud& cloud, const Eigen::Isometry3d& map_T_cloud,
                      const std::vector<uint32_t>* weights = nullptr, const std::vector<uint8_t>* labels = nullptr);

  /// Calls `visit` once per exported cluster (the export filter applied), tile by tile in
  /// a repeatable order, cells in row-major order within a tile.
  void forEach(const std::function<void(const MapPoint&)>& visit) const;

  /// Calls `visit(cx, cy, clusters, n)` once per cell with an exported cluster (a cell of
  /// floating transients only is skipped), with its exported clusters,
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

  // 24 bytes: the position within its cell in 1/256ths of the cell (0.2 mm at 5 cm), z as
  // float, the colour in 8 bits, the point count saturating at 65535, the sum of the
  // points' range weights (what the means are weighted by), and the support: frames seen,
  // the last frame's number (mod 65536; so that a frame counts once), the nearest range in
  // 0.25 m steps and the labels seen. The cell index is not stored: clusters are
  // reached from their cell's list.
  struct Cluster {
    float z;
    int32_t next;           // next cluster of the same cell in the arena, -1 = none
    float weight;
    uint16_t count;
    uint8_t ox, oy;         // x, y offset within the cell
    uint8_t r, g, b;
    uint8_t frames, range_q, labels;
    uint16_t last_frame;    // number of the last frame that added to it, mod 65536
  };
  static_assert(sizeof(Cluster) == 24, "Cluster is meant to pack into 24 bytes");
  // A block of kBlockSide x kBlockSide cells (0.2 m at 5 cm) keeps the lowest z of its
  // clusters seen in min_cluster_frames frames: the ground of drop_floating_transients.
  static constexpr int kBlockSide = 4;
  static constexpr int kBlocksPerSide = kTileSide / kBlockSide;
  struct Tile {
    std::array<int32_t, kTileSide * kTileSide> first;  // first cluster of each cell, -1 = empty
    std::array<float, kBlocksPerSide * kBlocksPerSide> ground;  // +inf = none yet
    Tile() {
      first.fill(-1);
      ground.fill(std::numeric_limits<float>::infinity());
    }
  };
  static int blockOf(int local) {
    return (local / kTileSide / kBlockSide) * kBlocksPerSide + (local % kTileSide) / kBlockSide;
  }
  /// The ground near each block of tile (tx, ty): the lowest of the blocks within
  /// transient_radius_m, its neighbour tiles' included.
  std::array<float, kBlocksPerSide * kBlocksPerSide> groundNear(int64_t tx, int64_t ty) const;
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
    float weight;     // sum of the points' range weights
    uint8_t range_q;  // nearest range, 0.25 m steps
    uint8_t labels;
    bool far;         // every point beyond merge_range_m
    Tile* tile;
    int local;
  };
  static constexpr int kBatch = 32;
  /// Which of a cell's clusters the export filters keep (bit i: the cell's i-th in list
  /// order), and which filter left each of the others out (ExportStats).
  /// `ground_near` is the ground near the cell's block (groundNear()).
  uint32_t exportMask(int32_t head, float ground_near, ExportStats* why) const;
  /// `keep` less the passed objects among them (drop_passed_objects), counted in `dropped`.
  uint32_t dropPassed(int32_t head, uint32_t keep, size_t* dropped) const;
  /// Merges each run as one weighted point. Its cells' lists are prefetched first, since
  /// a frame's far points reach a new cell each, whose list is rarely in the cache.
  void addBatch(PendingRun* runs, int n, InsertCounts* counts);
  void add(const PendingRun& run, InsertCounts* counts);

  CloudMapParams params_;
  CloudMapStats stats_;
  std::unordered_map<uint64_t, std::unique_ptr<Tile>> tiles_;
  std::vector<std::unique_ptr<Cluster[]>> blocks_;
  // A direct-mapped cache of tile pointers in front of the hash table: a hash lookup per
  // point dominated the merge time. A frame's points out to 40 m fall in about a thousand
  // tiles, so the cache has 4096 slots (64 KB).
  static constexpr size_t kCacheSize = 4096;
  struct CacheEntry {
    uint64_t key = 0;
    Tile* tile = nullptr;
  };
  std::array<CacheEntry, kCacheSize> cache_{};
};

}  // namespace satloc::mapping
