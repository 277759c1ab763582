#include "satloc/maps/served_map.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>
#include <unistd.h>

#include "satloc/maps/map_error.h"
#include "satloc/maps/occupancy.h"

namespace satloc::maps {
namespace {

namespace fs = std::filesystem;
constexpr char kMagic[8] = {'S', 'L', 'O', 'C', 'M', 'A', 'P', '\0'};
constexpr uint32_t kVersion = 1;

/// 64-bit FNV-1a: a stable, dependency-free hash for cache file names.
uint64_t fnv1a(const std::string& text) {
  uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  return h;
}

template <typename T>
void put(std::ostream& out, const T& v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <typename T>
bool get(std::istream& in, T* v) {
  return static_cast<bool>(in.read(reinterpret_cast<char*>(v), sizeof(T)));
}

void putString(std::ostream& out, const std::string& s) {
  put<uint32_t>(out, static_cast<uint32_t>(s.size()));
  out.write(s.data(), static_cast<std::streamsize>(s.size()));
}
bool getString(std::istream& in, std::string* s) {
  uint32_t n = 0;
  if (!get(in, &n) || n > (1u << 20)) return false;
  s->resize(n);
  return static_cast<bool>(in.read(s->data(), n));
}

void putMat(std::ostream& out, const cv::Mat& m) {
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  put<int32_t>(out, c.rows);
  put<int32_t>(out, c.cols);
  put<int32_t>(out, c.type());
  out.write(reinterpret_cast<const char*>(c.data), static_cast<std::streamsize>(c.total() * c.elemSize()));
}
bool getMat(std::istream& in, const geo::GridGeometry& grid, cv::Mat* m) {
  int32_t rows = 0, cols = 0, type = 0;
  if (!get(in, &rows) || !get(in, &cols) || !get(in, &type)) return false;
  if (rows != grid.height || cols != grid.width || (type != CV_8SC1 && type != CV_8UC3)) return false;
  m->create(rows, cols, type);
  return static_cast<bool>(in.read(reinterpret_cast<char*>(m->data),
                                   static_cast<std::streamsize>(m->total() * m->elemSize())));
}

std::string describe(const MapBundleOptions& options, const LayerParams& p) {
  std::ostringstream s;
  s.precision(17);
  const FeatureParams& f = p.features;
  s << "v" << kVersion << " side " << options.max_image_side << " mode " << static_cast<int>(f.mode)
    << " g " << f.global_threshold << " r " << f.tophat_radius_m << " t " << f.tophat_threshold
    << " dark " << f.dark_features << " margin " << f.region_margin_m << " area " << f.min_area_m2
    << " lambda " << p.road_lambda_m << " floor " << p.road_floor << " dmax " << p.distance_max_m;
  return s.str();
}

}  // namespace

ServedMap buildServedMap(const MapBundle& bundle, const LayerParams& params) {
  ServedMap map;
  map.grid = bundle.grid;
  map.geo_origin = bundle.geo_origin;
  map.satellite_image = bundle.satellite;
  map.warnings = bundle.warnings;
  const double res = bundle.grid.resolution;
  const cv::Mat& valid = bundle.satellite_valid;
  map.layers["satellite"] = satelliteIntensityLayer(bundle);
  // One derived layer at a time, each encoded as soon as it is made: the float layers of a
  // 2 km map are 256 MB each, so holding them all (buildLayers) would double the peak memory.
  {
    const cv::Mat features = satelliteFeatures(bundle, params);
    map.layers["satellite_features"] = maskLayer(features, valid);
    map.layers["satellite_features_distance"] =
        scaledLayer(distanceToMask(features, res, params.distance_max_m), params.distance_max_m, valid);
  }
  if (bundle.hasRoad()) {
    map.layers["road"] = roadLayer(bundle);
    map.layers["road_likelihood"] = scaledLayer(
        roadLikelihood(bundle.road, res, params.road_lambda_m, params.road_floor), 1.0, bundle.road_valid);
  }
  return map;
}

std::string servedMapKey(const std::string& path, const MapBundleOptions& options,
                         const LayerParams& params) {
  std::ostringstream text;
  text << describe(options, params);
  const std::vector<std::string> files = bundleFiles(path);
  for (const auto& file : files) {
    std::error_code ec;
    const fs::path abs = fs::absolute(file, ec);
    text << "|" << abs.string() << " " << fs::file_size(file, ec) << " "
         << fs::last_write_time(file, ec).time_since_epoch().count();
  }
  std::ifstream yaml(files.front());
  text << "|" << yaml.rdbuf();
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(fnv1a(text.str())));
  return hex;
}

bool writeServedMap(const std::string& file, const ServedMap& map) {
  const std::string tmp = file + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return false;
    out.write(kMagic, sizeof(kMagic));
    put(out, kVersion);
    put<int32_t>(out, map.grid.width);
    put<int32_t>(out, map.grid.height);
    for (double v : {map.grid.resolution, map.grid.origin.x(), map.grid.origin.y(),
                     map.geo_origin.lat, map.geo_origin.lon, map.geo_origin.alt}) {
      put(out, v);
    }
    put<uint32_t>(out, static_cast<uint32_t>(map.warnings.size()));
    for (const auto& w : map.warnings) putString(out, w);
    putMat(out, map.satellite_image);
    put<uint32_t>(out, static_cast<uint32_t>(map.layers.size()));
    for (const auto& [name, layer] : map.layers) {
      putString(out, name);
      putMat(out, layer);
    }
    if (!out.flush()) {
      std::error_code ec;
      fs::remove(tmp, ec);
      return false;
    }
  }
  std::error_code ec;
  fs::rename(tmp, file, ec);
  if (ec) fs::remove(tmp, ec);
  return !ec;
}

std::optional<ServedMap> readServedMap(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  char magic[sizeof(kMagic)];
  uint32_t version = 0;
  if (!in.read(magic, sizeof(magic)) || !std::equal(magic, magic + sizeof(magic), kMagic) ||
      !get(in, &version) || version != kVersion) {
    return std::nullopt;
  }
  ServedMap map;
  int32_t w = 0, h = 0;
  double v[6];
  if (!get(in, &w) || !get(in, &h)) return std::nullopt;
  for (double& x : v) {
    if (!get(in, &x)) return std::nullopt;
  }
  map.grid.width = w;
  map.grid.height = h;
  map.grid.resolution = v[0];
  map.grid.origin = {v[1], v[2]};
  map.geo_origin = {v[3], v[4], v[5]};
  uint32_t n = 0;
  if (!get(in, &n) || n > 1000) return std::nullopt;
  map.warnings.resize(n);
  for (auto& warning : map.warnings) {
    if (!getString(in, &warning)) return std::nullopt;
  }
  if (!getMat(in, map.grid, &map.satellite_image) || map.satellite_image.type() != CV_8UC3) return std::nullopt;
  if (!get(in, &n) || n > 100) return std::nullopt;
  for (uint32_t i = 0; i < n; ++i) {
    std::string name;
    cv::Mat layer;
    if (!getString(in, &name) || !getMat(in, map.grid, &layer) || layer.type() != CV_8SC1) return std::nullopt;
    map.layers[name] = layer;
  }
  if (in.peek() != std::char_traits<char>::eof()) return std::nullopt;  // trailing bytes: damaged
  return map;
}

ServedMap loadServedMap(const std::string& path, const MapBundleOptions& options,
                        const LayerParams& params, const std::string& cache_dir,
                        bool* from_cache) {
  if (from_cache) *from_cache = false;
  std::string file;
  std::vector<std::string> cache_warnings;
  if (!cache_dir.empty()) {
    file = (fs::path(cache_dir) / (servedMapKey(path, options, params) + ".slmap")).string();
    if (fs::exists(file)) {
      if (std::optional<ServedMap> cached = readServedMap(file)) {
        if (from_cache) *from_cache = true;
        return *cached;
      }
      cache_warnings.push_back(file + ": damaged map cache file, rebuilding it");
    }
  }
  ServedMap map = buildServedMap(loadMapBundle(path, options), params);
  if (!file.empty()) {
    std::error_code ec;
    fs::create_directories(cache_dir, ec);
    if (ec || !writeServedMap(file, map)) cache_warnings.push_back(cache_dir + ": cannot write the map cache");
  }
  map.warnings.insert(map.warnings.end(), cache_warnings.begin(), cache_warnings.end());
  return map;
}

cv::Mat previewLayer(const cv::Mat& layer, int max_side, int* factor) {
  const int side = std::max(layer.rows, layer.cols);
  const int k = max_side > 0 ? (side + max_side - 1) / max_side : 1;
  if (factor) *factor = std::max(k, 1);
  if (k <= 1) return layer;
  // Crop to whole blocks, keeping the bottom-left corner where the grid's origin is. The
  // block sums are integers, one preview row at a time (a float copy of a 2 km map's layer
  // for cv::resize would be 256 MB).
  const int rows = layer.rows / k * k, cols = layer.cols / k * k, top = layer.rows - rows;
  cv::Mat out(rows / k, cols / k, CV_8SC1);
  std::vector<int> sums(out.cols);
  const double area = static_cast<double>(k) * k;
  for (int r = 0; r < out.rows; ++r) {
    std::fill(sums.begin(), sums.end(), 0);
    for (int dy = 0; dy < k; ++dy) {
      const int8_t* src = layer.ptr<int8_t>(top + r * k + dy);
      for (int c = 0; c < out.cols; ++c, src += k) {
        for (int dx = 0; dx < k; ++dx) sums[c] += src[dx];
      }
    }
    int8_t* o = out.ptr<int8_t>(r);
    for (int c = 0; c < out.cols; ++c) {
      const double mean = sums[c] / area;
      o[c] = mean < 0.0 ? int8_t{-1} : static_cast<int8_t>(cvRound(mean));
    }
  }
  return out;
}

}  // namespace satloc::maps
