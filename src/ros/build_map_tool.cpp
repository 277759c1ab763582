// build_map (DESIGN §5): rebuilds the merged cloud and the road overlay of a drive offline,
//   build_map --dataset DATASET --trajectory T.tum --out OUT [options]
// from the bag's rectified stereo pairs (MR-SGBM with the stereo_depth defaults, as the
// online chain computes them) placed by the trajectory. A C++ program rather than a Python
// tool: the stereo, merge and overlay cores are C++, and the bag's 1024x768 pairs are read
// and converted without a copy through Python (the 2 km drive is a 7 GB bag).
// Writes OUT/cloud.ply (and cloud.pcd with --pcd), OUT/overlay.png with overlay.pgw and
// overlay.yaml, and OUT/build_map.json: the figures of DESIGN §9's mapping.json and more.
#include <malloc.h>
#include <sys/resource.h>
#include <time.h>
#include <yaml-cpp/yaml.h>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <bitset>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <unordered_map>

#include "satloc/mapping/cloud_io.h"
#include "satloc/mapping/overlay.h"
#include "satloc/mapping/thinning.h"
#include "satloc/mapping/trajectory.h"
#include "satloc/maps/map_bundle.h"
#include "satloc/ros/bag_stereo.h"
#include "satloc/stereo/mr_sgbm.h"

namespace fs = std::filesystem;
using namespace satloc;

namespace {

struct Options {
  std::string dataset, trajectory, out, config, stereo_mode = "3way";
  long every = 1;
  long max_frames = 0;
  bool labels = false, pcd = false, quiet = false, support = false;
};

const char* kUsage =
    "usage: build_map --dataset DATASET --trajectory T.tum --out OUT [--config CLOUD_MAPPER.yaml]\n"
    "                 [--every N] [--max-frames N] [--stereo-mode MODE] [--labels] [--pcd] [--support] [--quiet]\n"
    "  --every N       use every Nth stereo pair (default 1)\n"
    "  --max-frames N  stop after N used pairs (default: all)\n"
    "  --stereo-mode M the matcher (stereo_depth's mode: sgbm, 3way, hh4, tsgm; default 3way)\n"
    "  --labels        read DATASET/gt_disparity/NNNNNN_label.png (simulator) to count the overlay's\n"
    "                  road pixels that come from moving objects (build_map.json overlay.dynamic_pct)\n"
    "  --pcd           also write OUT/cloud.pcd\n"
    "  --support       also write OUT/cloud_support.bin: per point of cloud.ply, in its order, 4 bytes:\n"
    "                  frames seen, nearest range in 0.25 m steps, labels seen (bit k: label k), 0\n";

long toInt(const std::string& flag, const std::string& text) {
  size_t used = 0;
  long v = 0;
  try {
    v = std::stol(text, &used);
  } catch (const std::exception&) {
  }
  if (used == 0 || used != text.size()) throw std::invalid_argument(flag + " needs an integer, not '" + text + "'");
  return v;
}

Options parseArgs(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
      return argv[++i];
    };
    if (a == "--dataset") o.dataset = value();
    else if (a == "--trajectory") o.trajectory = value();
    else if (a == "--out") o.out = value();
    else if (a == "--config") o.config = value();
    else if (a == "--every") o.every = toInt(a, value());
    else if (a == "--max-frames") o.max_frames = toInt(a, value());
    else if (a == "--stereo-mode") o.stereo_mode = value();
    else if (a == "--labels") o.labels = true;
    else if (a == "--pcd") o.pcd = true;
    else if (a == "--quiet") o.quiet = true;
    else if (a == "--support") o.support = true;
    else if (a == "-h" || a == "--help") throw std::invalid_argument("");
    else throw std::invalid_argument("unknown argument " + a);
  }
  if (o.dataset.empty() || o.trajectory.empty() || o.out.empty())
    throw std::invalid_argument("--dataset, --trajectory and --out are required");
  if (o.every < 1) throw std::invalid_argument("--every must be >= 1");
  stereo::sgbmModeFromString(o.stereo_mode);  // names a bad mode before any work
  return o;
}

/// The merge and overlay keys of config/cloud_mapper.yaml (the node's file), if given.
void readConfig(const std::string& path, mapping::CloudMapParams* c, mapping::OverlayParams* o) {
  if (path.empty()) return;
  YAML::Node y;
  try {
    y = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  auto get = [&](const char* key, auto* v) {
    if (y[key]) *v = y[key].as<std::decay_t<decltype(*v)>>();
  };
  get("cell_size", &c->cell_size);
  get("z_tolerance", &c->z_tolerance);
  get("max_clusters_per_cell", &c->max_clusters_per_cell);
  get("max_clusters", &c->max_clusters);
  get("max_range_m", &c->max_range_m);
  get("min_cluster_points", &c->min_cluster_points);
  get("min_cluster_frames", &c->min_cluster_frames);
  get("range_weight_power", &c->range_weight_power);
  get("merge_range_m", &c->merge_range_m);
  get("drop_passed_objects", &c->drop_passed_objects);
  get("drop_floating_transients", &c->drop_floating_transients);
  get("transient_height_m", &c->transient_height_m);
  get("transient_radius_m", &c->transient_radius_m);
  get("point_spacing_m", &c->point_spacing_m);
  get("overlay_resolution", &o->resolution);
  get("overlay_max_range_m", &o->max_range_m);
  get("overlay_max_height_m", &o->max_height_m);
  get("overlay_alpha", &o->alpha);
  get("overlay_margin_m", &o->margin_m);
  get("overlay_max_tiles", &o->max_tiles);
}

/// Distinct x-y cells of the raw accumulated clouds (a bit per cell, in 32 x 32 tiles).
class CellCounter {
 public:
  explicit CellCounter(double cell) : cell_(cell) {}
  /// Counts the cells of the points of `cloud` (placed by T) within `max_range` of its origin.
  void add(const stereo::PointCloud& cloud, const Eigen::Isometry3d& T,
           float max_range = std::numeric_limits<float>::infinity()) {
    const Eigen::Affine3f Tf = T.cast<float>();
    const float r2 = max_range * max_range;
    for (const auto& q : cloud.xyz) {
      if (q.x * q.x + q.y * q.y + q.z * q.z > r2) continue;
      const Eigen::Vector3f p = Tf * Eigen::Vector3f(q.x, q.y, q.z);
      if (!p.allFinite() || p.cwiseAbs().maxCoeff() > 1e6f) continue;
      const int64_t cx = static_cast<int64_t>(std::floor(p.x() / cell_));
      const int64_t cy = static_cast<int64_t>(std::floor(p.y() / cell_));
      const uint64_t key = (static_cast<uint64_t>(static_cast<uint32_t>(cx >> 5)) << 32) |
                           static_cast<uint32_t>(cy >> 5);
      auto& bits = tiles_[key];
      const size_t k = static_cast<size_t>(((cy & 31) << 5) | (cx & 31));
      if (!bits.test(k)) {
        bits.set(k);
        ++count_;
      }
    }
  }
  size_t count() const { return count_; }

 private:
  double cell_;
  std::unordered_map<uint64_t, std::bitset<1024>> tiles_;
  size_t count_ = 0;
};

/// The --support file: 4 bytes per exported cluster, in the order of cloud.ply.
void writeSupport(const std::string& path, const mapping::CloudMap& map) {
  mapping::writeAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    map.forEach([&out](const mapping::MapPoint& p) {
      const uint8_t rec[4] = {p.frames, static_cast<uint8_t>(std::lround(p.min_range_m / 0.25f)), p.labels, 0};
      out.write(reinterpret_cast<const char*>(rec), 4);
    });
    if (!out.flush()) throw std::runtime_error("write to " + tmp + " failed");
  });
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

/// CPU time of this thread (ms): unlike the wall clock, not inflated by other processes
/// sharing the cores.
double threadCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec / 1e6;
}

double peakRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;  // ru_maxrss is in KiB on Linux
}

/// Labels of the cloud's points from the simulator's label image of the pair, through the
/// same reprojection (the labels ride as the grey "colour" of the points).
std::vector<uint8_t> pointLabels(const cv::Mat& disparity, const cv::Mat& label_img, const stereo::StereoModel& model,
                                 const stereo::CloudLimits& limits) {
  const stereo::PointCloud lc = stereo::reprojectToCloud(disparity, label_img, model, limits);
  std::vector<uint8_t> labels(lc.size());
  for (size_t i = 0; i < lc.size(); ++i) labels[i] = lc.rgb[i][0];
  return labels;
}

struct OverlayCount {
  size_t road = 0, labelled = 0, moving = 0;
};

/// The overlay's road-corridor pixels (the bundle's road mask) and how many of them have a
/// label, and a moving-object one (label 2 of the simulator, DESIGN §4 labels.yaml).
OverlayCount countRoadPixels(const mapping::OverlayCanvas& canvas, const maps::MapBundle& bundle) {
  OverlayCount n;
  if (!bundle.hasRoad()) return n;
  const int k = canvas.grid().width / bundle.grid.width;
  canvas.forEachKnown([&](int col, int row, const mapping::OverlayPixel& p) {
    if (bundle.road.at<uchar>(row / k, col / k) == 0) return;
    ++n.road;
    if (p.label == mapping::kNoLabel) return;
    ++n.labelled;
    if (p.label == 2) ++n.moving;
  });
  return n;
}

int run(const Options& o) {
  const auto t_start = std::chrono::steady_clock::now();
  mapping::CloudMapParams map_params;
  mapping::OverlayParams overlay_params;
  readConfig(o.config, &map_params, &overlay_params);
  const maps::MapBundle bundle = maps::loadMapBundle((fs::path(o.dataset) / "map").string());
  const mapping::Trajectory trajectory = mapping::Trajectory::readTum(o.trajectory);
  BagStereoReader bag((fs::path(o.dataset) / "drive.bag").string());
  stereo::StereoParams stereo_params;
  stereo_params.mode = stereo::sgbmModeFromString(o.stereo_mode);
  stereo::MrSgbm sgbm{stereo_params};
  const stereo::CloudLimits limits;
  mapping::CloudMap map(map_params);
  mapping::OverlayCanvas canvas(bundle.grid, overlay_params);
  CellCounter raw_cells(map_params.cell_size);
  // The raw cells that points within each range see: what a range limit would keep.
  const std::vector<float> ranges = {10.f, 15.f, 20.f, 25.f, 30.f};
  std::vector<CellCounter> raw_cells_within(ranges.size(), CellCounter(map_params.cell_size));
  fs::create_directories(o.out);

  std::vector<double> map_ms, map_cpu_ms, thin_cpu_ms, insert_cpu_ms, paste_cpu_ms, stereo_ms;
  double peak_map_mb = 0.0;
  size_t used = 0, no_pose = 0, labelled_frames = 0, raw_points = 0, thinned_points = 0;
  double first_stamp = 0.0, last_stamp = 0.0;
  StereoPair pair;
  mapping::ThinnedCloud thin;  // reused from pair to pair, as cloud_mapper does
  while (bag.next(&pair)) {
    if (pair.index % o.every != 0) continue;
    if (o.max_frames > 0 && static_cast<long>(used) >= o.max_frames) break;
    const auto map_T_base = trajectory.at(pair.stamp);
    if (!map_T_base) {
      ++no_pose;
      continue;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const cv::Mat disparity = sgbm.compute(pair.left_bgr, pair.right_bgr);
    const stereo::PointCloud cloud = stereo::reprojectToCloud(disparity, pair.left_bgr, bag.model(), limits);
    const auto t1 = std::chrono::steady_clock::now();
    std::vector<uint8_t> labels;
    if (o.labels) {
      char name[32];
      std::snprintf(name, sizeof(name), "%06zu_label.png", pair.index);
      const fs::path label_path = fs::path(o.dataset) / "gt_disparity" / name;
      const cv::Mat label_img = fs::exists(label_path) ? cv::imread(label_path.string(), cv::IMREAD_UNCHANGED) : cv::Mat();
      if (!label_img.empty()) {
        labels = pointLabels(disparity, label_img, bag.model(), limits);
        ++labelled_frames;
      }
    }
    const Eigen::Isometry3d map_T_cloud = *map_T_base * bag.baseTOptical();
    const double cpu0 = threadCpuMs();
    const auto t2 = std::chrono::steady_clock::now();
    mapping::thinCloud(cloud, map_params.point_spacing_m, &thin);
    thinned_points += thin.cloud.size();
    const double cpu_thin = threadCpuMs();
    const std::vector<uint8_t> thin_labels = labels.empty() ? labels : mapping::atRunStarts(thin, labels);
    const double cpu_labels = threadCpuMs();  // (diagnostics, not cloud_mapper's work: not timed)
    map.insert(thin.cloud, map_T_cloud, &thin.weight, o.support && !labels.empty() ? &thin_labels : nullptr);
    const double cpu1 = threadCpuMs();
    canvas.paste(thin.cloud, map_T_cloud, *map_T_base, labels.empty() ? nullptr : &thin_labels);
    const auto t3 = std::chrono::steady_clock::now();
    const double cpu2 = threadCpuMs();
    map_cpu_ms.push_back(cpu2 - cpu0 - (cpu_labels - cpu_thin));
    thin_cpu_ms.push_back(cpu_thin - cpu0);
    insert_cpu_ms.push_back(cpu1 - cpu_labels);
    paste_cpu_ms.push_back(cpu2 - cpu1);
    peak_map_mb = std::max(peak_map_mb, map.memoryBytes() / 1e6);
    raw_cells.add(cloud, map_T_cloud);
    for (size_t k = 0; k < ranges.size(); ++k) raw_cells_within[k].add(cloud, map_T_cloud, ranges[k]);
    raw_points += cloud.size();
    stereo_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    map_ms.push_back(std::chrono::duration<double, std::milli>(t3 - t2).count());
    if (used++ == 0) first_stamp = pair.stamp;
    last_stamp = pair.stamp;
    if (!o.quiet && used % 50 == 0)
      std::fprintf(stderr, "build_map: pair %zu of %zu, %zu clusters\n", pair.index + 1, bag.pairCount(), map.stats().clusters);
  }
  if (used == 0) throw std::runtime_error(o.trajectory + ": no stereo pair of the bag has a pose in the trajectory");

  const size_t cloud_bytes = mapping::writePly((fs::path(o.out) / "cloud.ply").string(), map);
  const mapping::GridFileStats grid = mapping::writeGridPly((fs::path(o.out) / "cloud_grid.ply").string(), map);
  if (o.pcd) mapping::writePcd((fs::path(o.out) / "cloud.pcd").string(), map);
  if (o.support) writeSupport((fs::path(o.out) / "cloud_support.bin").string(), map);
  const mapping::CloudMapStats s = map.stats();
  const mapping::ExportStats kept = map.exportStats();
  map.clear();  // the overlay's strips need little, but give the map's memory back first
  malloc_trim(0);
  const geo::GridGeometry image = mapping::writeOverlay((fs::path(o.out) / "overlay.png").string(), canvas,
                                                        bundle.satellite, bundle.geo_origin);
  const OverlayCount road = countRoadPixels(canvas, bundle);

  // A raw point is what stereo_depth publishes: a PointCloud2 of float32 x, y, z, rgb
  // (point_step 16). The merged map is compared in its compact grid file (8 bytes a
  // cluster) and in the float PLY (19 bytes) for viewers.
  const double raw_bytes = 16.0 * raw_points;
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  std::string within = "{";
  for (size_t k = 0; k < ranges.size(); ++k)
    within += (k ? ", \"" : "\"") + std::to_string(static_cast<int>(ranges[k])) + "\": " +
              std::to_string(100.0 * raw_cells_within[k].count() / std::max<size_t>(raw_cells.count(), 1));
  within += "}";
  char json[4096];
  std::snprintf(json, sizeof(json),
      "{\"dataset\": \"%s\", \"trajectory\": \"%s\", \"first_stamp\": %.6f, \"last_stamp\": %.6f,\n"
      " \"pairs_in_bag\": %zu, \"pairs_used\": %zu, \"every\": %ld,\n"
      " \"pairs_without_pose\": %zu, \"raw_points\": %zu, \"raw_point_bytes\": 16, \"raw_bytes\": %.0f,\n"
      " \"cloud_points\": %zu, \"cloud_bytes\": %zu, \"ply_size_ratio_pct\": %.4f,\n"
      " \"grid_bytes\": %zu, \"grid_tiles\": %zu, \"grid_clamped_z\": %zu, \"size_ratio_pct\": %.4f,\n"
      " \"raw_cells\": %zu, \"kept_cells\": %zu, \"occupied_kept_pct\": %.4f, \"cell_size_m\": %g,\n"
      " \"raw_cells_pct_seen_within_m\": %s,\n"
      " \"filters\": {\"invalid_points\": %zu, \"max_range_m\": %g, \"out_of_range_points\": %zu,\n"
      "   \"max_clusters\": %zu, \"dropped_points\": %zu, \"min_cluster_points\": %u,\n"
      "   \"range_weight_power\": %g, \"merge_range_m\": %g, \"far_dropped_points\": %zu, \"far_clusters\": %zu,\n"
      "   \"min_cluster_frames\": %u, \"few_frames_clusters\": %zu, \"few_points_clusters\": %zu,\n"
      "   \"drop_passed_objects\": %s, \"passed_clusters\": %zu,\n"
      "   \"drop_floating_transients\": %s, \"transient_clusters\": %zu, \"transient_cells\": %zu,\n"
      "   \"outlier_clusters\": %zu, \"outlier_points\": %zu, \"merged_clusters\": %zu,\n"
      "   \"point_spacing_m\": %g, \"thinned_points\": %zu},\n"
      " \"overlay\": {\"resolution_m\": %g, \"width\": %d, \"height\": %d, \"known_px\": %zu, \"tiles\": %zu,\n"
      "   \"road_px\": %zu, \"road_labelled_px\": %zu, \"road_moving_px\": %zu, \"labelled_pairs\": %zu,\n"
      "   \"dynamic_pct\": %.4f},\n"
      " \"ms_median\": %.3f, \"cpu_ms_median\": %.3f, \"thin_cpu_ms_median\": %.3f, \"insert_cpu_ms_median\": %.3f,\n"
      " \"paste_cpu_ms_median\": %.3f,"
      " \"stereo_ms_median\": %.3f, \"peak_rss_mb\": %.1f, \"peak_map_mb\": %.1f, \"overlay_tiles_mb\": %.1f,\n"
      " \"wall_s\": %.1f}\n",
      o.dataset.c_str(), o.trajectory.c_str(), first_stamp, last_stamp, bag.pairCount(), used, o.every, no_pose,
      raw_points, raw_bytes, kept.clusters, cloud_bytes, 100.0 * cloud_bytes / std::max(raw_bytes, 1.0), grid.bytes,
      grid.tiles, grid.clamped, 100.0 * grid.bytes / std::max(raw_bytes, 1.0), raw_cells.count(), kept.cells,
      100.0 * kept.cells / std::max<size_t>(raw_cells.count(), 1), map_params.cell_size, within.c_str(), s.invalid,
      map_params.max_range_m, s.out_of_range, map_params.max_clusters, s.dropped, map_params.min_cluster_points,
      map_params.range_weight_power, map_params.merge_range_m, s.far_dropped, kept.far_clusters,
      map_params.min_cluster_frames, kept.few_frames_clusters, kept.few_points_clusters,
      map_params.drop_passed_objects ? "true" : "false", kept.passed_clusters,
      map_params.drop_floating_transients ? "true" : "false", kept.transient_clusters, kept.transient_cells,
      kept.outlier_clusters, kept.outlier_points, s.clusters, map_params.point_spacing_m, thinned_points,
      overlay_params.resolution, image.width, image.height,
      canvas.knownPixels(), canvas.tiles(), road.road, road.labelled, road.moving, labelled_frames,
      road.labelled ? 100.0 * road.moving / road.labelled : 0.0, median(map_ms), median(map_cpu_ms),
      median(thin_cpu_ms), median(insert_cpu_ms), median(paste_cpu_ms), median(stereo_ms), peakRssMb(), peak_map_mb,
      canvas.tiles() * 256.0 * 256.0 * 8 / 1e6, wall_s);
  mapping::writeAtomically((fs::path(o.out) / "build_map.json").string(), [&](const std::string& tmp) {
    std::ofstream(tmp) << json;
  });
  std::printf("build_map: %zu pairs -> %s/cloud.ply (%zu points, %.1f MB, %.2f %% of the raw %.0f MB), cloud_grid.ply "
              "(%.1f MB, %.2f %%), %.2f %% of the raw cells kept; overlay.png %dx%d px at %g m\n",
              used, o.out.c_str(), kept.clusters, cloud_bytes / 1e6, 100.0 * cloud_bytes / std::max(raw_bytes, 1.0),
              raw_bytes / 1e6, grid.bytes / 1e6, 100.0 * grid.bytes / std::max(raw_bytes, 1.0),
              100.0 * kept.cells / std::max<size_t>(raw_cells.count(), 1), image.width, image.height,
              overlay_params.resolution);
  std::printf("build_map: merge + overlay %.2f ms per pair (median; %.2f ms of CPU), stereo %.0f ms, peak memory %.0f MB, "
              "%.0f s\n", median(map_ms), median(map_cpu_ms), median(stereo_ms), peakRssMb(), wall_s);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  try {
    o = parseArgs(argc, argv);
  } catch (const std::exception& e) {
    if (*e.what()) std::fprintf(stderr, "build_map: %s\n", e.what());
    std::fputs(kUsage, stderr);
    return 2;
  }
  try {
    return run(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "build_map: error: %s\n", e.what());
    return 1;
  }
}
