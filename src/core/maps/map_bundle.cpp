#include "satloc/maps/map_bundle.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <set>
#include <sstream>

#include "satloc/maps/map_error.h"
#include "satloc/maps/raster_io.h"

namespace satloc::maps {
namespace {

namespace fs = std::filesystem;

const std::set<std::string> kKnownKeys = {"satellite", "road",   "road_negate",
                                          "resolution", "origin", "geo_origin"};

/// Reads a scalar field, turning yaml-cpp's conversion errors into one naming the field.
template <typename T>
T scalar(const YAML::Node& node, const std::string& field, const std::string& file,
         const char* kind) {
  if (!node.IsScalar()) throw MapError(file + ": field '" + field + "' must be " + kind);
  try {
    return node.as<T>();
  } catch (const YAML::Exception&) {
    throw MapError(file + ": field '" + field + "' must be " + kind + ", got '" +
                   node.Scalar() + "'");
  }
}

double number(const YAML::Node& node, const std::string& field, const std::string& file) {
  const double v = scalar<double>(node, field, file, "a number");
  if (!std::isfinite(v)) throw MapError(file + ": field '" + field + "' must be finite");
  return v;
}

/// The fields of map.yaml, parsed and type-checked.
struct BundleFields {
  std::string satellite, road;
  bool road_negate = false;
  double resolution = 0.0;
  std::optional<Eigen::Vector2d> origin;
  std::optional<geo::GeoPoint> geo_origin;
};

std::optional<geo::GeoPoint> parseGeoOrigin(const YAML::Node& node, const std::string& file) {
  if (!node) return std::nullopt;
  if (!node.IsMap() || !node["lat"] || !node["lon"]) {
    throw MapError(file + ": field 'geo_origin' must be a map {lat: deg, lon: deg, alt: m}");
  }
  geo::GeoPoint p;
  p.lat = number(node["lat"], "geo_origin.lat", file);
  p.lon = number(node["lon"], "geo_origin.lon", file);
  if (node["alt"]) p.alt = number(node["alt"], "geo_origin.alt", file);
  if (std::abs(p.lat) > 90.0 || std::abs(p.lon) > 180.0) {
    throw MapError(file + ": field 'geo_origin' is outside lat [-90, 90], lon [-180, 180]");
  }
  return p;
}

std::optional<Eigen::Vector2d> parseOrigin(const YAML::Node& node, const std::string& file) {
  if (!node) return std::nullopt;
  if (!node.IsSequence() || node.size() < 2 || node.size() > 3) {
    throw MapError(file + ": field 'origin' must be a list [x0, y0, yaw] in metres and radians");
  }
  const Eigen::Vector2d xy(number(node[0], "origin[0]", file), number(node[1], "origin[1]", file));
  if (node.size() == 3 && number(node[2], "origin[2]", file) != 0.0) {
    throw MapError(file + ": field 'origin' has a non-zero yaw; maps must be north-up");
  }
  return xy;
}

BundleFields parseFields(const std::string& file, std::vector<std::string>* warnings) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(file);
  } catch (const YAML::BadFile&) {
    throw MapError(file + ": cannot be read");
  } catch (const YAML::Exception& e) {
    throw MapError(file + ": not valid YAML (" + e.what() + ")");
  }
  if (!root.IsMap()) throw MapError(file + ": must be a YAML map of the bundle's fields");
  for (const auto& kv : root) {
    if (!kv.first.IsScalar()) {  // "? [a, b]: 1" (fuzzing found yaml-cpp's uncaught bad conversion)
      throw MapError(file + ": a key at line " + std::to_string(kv.first.Mark().line + 1) +
                     " is a list or map; the bundle's keys are plain names");
    }
    const std::string key = kv.first.Scalar();
    if (!kKnownKeys.count(key)) warnings->push_back(file + ": unknown field '" + key + "' ignored");
  }
  BundleFields f;
  if (!root["satellite"]) throw MapError(file + ": field 'satellite' is missing");
  f.satellite = scalar<std::string>(root["satellite"], "satellite", file, "a file name");
  if (root["road"] && !root["road"].IsNull()) {
    f.road = scalar<std::string>(root["road"], "road", file, "a file name");
  }
  if (root["road_negate"]) f.road_negate = scalar<bool>(root["road_negate"], "road_negate", file, "true or false");
  if (!root["resolution"]) throw MapError(file + ": field 'resolution' is missing");
  f.resolution = number(root["resolution"], "resolution", file);
  if (f.resolution <= 0.0) throw MapError(file + ": field 'resolution' must be > 0 (metres per pixel)");
  f.origin = parseOrigin(root["origin"], file);
  f.geo_origin = parseGeoOrigin(root["geo_origin"], file);
  return f;
}

std::string resolve(const std::string& yaml_file, const std::string& name) {
  const fs::path p(name);
  return p.is_absolute() ? p.string() : (fs::path(yaml_file).parent_path() / p).string();
}

/// Satellite image, grid and geo origin: resampled if georeferenced, else as declared.
void loadSatellite(const BundleFields& f, const std::string& yaml, int max_side, MapBundle* b) {
  const std::string file = resolve(yaml, f.satellite);
  if (fs::is_regular_file(file) && isGeoreferenced(file)) {
    LocalRaster local = warpToLocalGrid(file, f.resolution, f.geo_origin, max_side);
    b->satellite = local.raster.bgr;
    b->satellite_valid = local.raster.valid;
    b->grid = local.grid;
    b->geo_origin = local.geo_origin;
    if (f.origin && (*f.origin - local.grid.origin).norm() > f.resolution) {
      std::ostringstream w;
      w << yaml << ": field 'origin' ignored: the georeference of " << file
        << " puts the lower-left corner at [" << local.grid.origin.x() << ", "
        << local.grid.origin.y() << "]";
      b->warnings.push_back(w.str());
    }
    return;
  }
  if (!f.origin) throw MapError(yaml + ": field 'origin' is missing (needed: " + file + " has no georeference)");
  if (!f.geo_origin) throw MapError(yaml + ": field 'geo_origin' is missing (needed: " + file + " has no georeference)");
  Raster raster = readRaster(file, max_side);
  b->satellite = raster.bgr;
  b->satellite_valid = raster.valid;
  b->grid.width = raster.bgr.cols;
  b->grid.height = raster.bgr.rows;
  b->grid.resolution = f.resolution;
  b->grid.origin = *f.origin;
  b->geo_origin = *f.geo_origin;
}

void loadRoad(const BundleFields& f, const std::string& yaml, int max_side, MapBundle* b) {
  if (f.road.empty()) {
    b->warnings.push_back(yaml + ": no 'road' field; the bundle has no road map");
    return;
  }
  const std::string file = resolve(yaml, f.road);
  const bool warp = fs::is_regular_file(file) && isGeoreferenced(file);
  Raster raster = warp ? warpOntoGrid(file, b->grid, b->geo_origin, max_side) : readRaster(file, max_side);
  if (raster.bgr.cols != b->grid.width || raster.bgr.rows != b->grid.height) {
    std::ostringstream msg;
    msg << file << ": the road map is " << raster.bgr.cols << "x" << raster.bgr.rows
        << " pixels but the satellite image is " << b->grid.width << "x" << b->grid.height;
    throw MapError(msg.str());
  }
  cv::Mat grey;
  cv::cvtColor(raster.bgr, grey, cv::COLOR_BGR2GRAY);
  // The paper's polarity: roads dark on white, unless road_negate.
  b->road = f.road_negate ? grey >= 128 : grey < 128;
  b->road_valid = raster.valid;
}

std::string yamlPath(const std::string& path) {
  const fs::path p(path);
  const std::string yaml = fs::is_directory(p) ? (p / "map.yaml").string() : p.string();
  if (!fs::is_regular_file(yaml)) {
    throw MapError(yaml + ": no such file (expected a map bundle folder or its map.yaml)");
  }
  return yaml;
}

}  // namespace

std::vector<std::string> bundleFiles(const std::string& path) {
  const std::string yaml = yamlPath(path);
  std::vector<std::string> warnings;
  const BundleFields fields = parseFields(yaml, &warnings);
  std::vector<std::string> files = {yaml, resolve(yaml, fields.satellite)};
  if (!fields.road.empty()) files.push_back(resolve(yaml, fields.road));
  return files;
}

MapBundle loadMapBundle(const std::string& path, const MapBundleOptions& options) {
  const std::string yaml = yamlPath(path);
  MapBundle bundle;
  bundle.yaml_path = yaml;
  const BundleFields fields = parseFields(yaml, &bundle.warnings);
  loadSatellite(fields, yaml, options.max_image_side, &bundle);
  loadRoad(fields, yaml, options.max_image_side, &bundle);
  return bundle;
}

}  // namespace satloc::maps
