#include "satloc/mapping/overlay.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>

#include "satloc/mapping/cloud_io.h"

namespace satloc::mapping {

void OverlayParams::validate() const {
  if (!(resolution > 0.0)) throw MappingError("overlay resolution must be > 0 m per pixel");
  if (!(max_range_m > 0.0)) throw MappingError("overlay max_range_m must be > 0 m");
  if (!std::isfinite(max_height_m)) throw MappingError("overlay max_height_m must be finite (m)");
  if (!(alpha > 0.0 && alpha <= 1.0)) throw MappingError("overlay alpha must be in (0, 1]");
  if (!(margin_m >= 0.0)) throw MappingError("overlay margin_m must be >= 0 m");
  if (max_tiles < 1) throw MappingError("overlay max_tiles must be >= 1");
}

OverlayCanvas::Tile::Tile()
    : px(kTileSide * kTileSide, OverlayPixel{std::numeric_limits<float>::infinity(), cv::Vec3b(0, 0, 0), kNoLabel}) {}

OverlayCanvas::OverlayCanvas(const geo::GridGeometry& satellite, const OverlayParams& params)
    : params_(params), satellite_(satellite) {
  params_.validate();
  if (satellite.width <= 0 || satellite.height <= 0 || !(satellite.resolution > 0.0))
    throw MappingError("the satellite grid is empty or has no resolution");
  const double ratio = satellite.resolution / params_.resolution;
  factor_ = static_cast<int>(std::lround(ratio));
  if (factor_ < 1 || std::abs(ratio - factor_) > 1e-6 * ratio)
    throw MappingError("overlay resolution " + std::to_string(params_.resolution) +
                       " m must divide the satellite's " + std::to_string(satellite.resolution) +
                       " m by an integer factor");
  grid_ = satellite;
  grid_.width = satellite.width * factor_;
  grid_.height = satellite.height * factor_;
  grid_.resolution = satellite.resolution / factor_;
  tiles_x_ = static_cast<size_t>((grid_.width + kTileSide - 1) / kTileSide);
  tiles_.resize(tiles_x_ * static_cast<size_t>((grid_.height + kTileSide - 1) / kTileSide));
}

OverlayCanvas::Tile* OverlayCanvas::tileAt(int col, int row, bool create) {
  auto& tile = tiles_[tileIndex(col, row)];
  if (!tile && create && tile_count_ < params_.max_tiles) {
    tile = std::make_unique<Tile>();
    ++tile_count_;
  }
  return tile.get();
}

const OverlayCanvas::Tile* OverlayCanvas::findTile(int col, int row) const { return tiles_[tileIndex(col, row)].get(); }

OverlayCounts OverlayCanvas::paste(const stereo::PointCloud& cloud, const Eigen::Isometry3d& map_T_cloud,
                                   const Eigen::Isometry3d& map_T_base, const std::vector<uint8_t>* labels) {
  if (!map_T_cloud.matrix().allFinite() || !map_T_base.matrix().allFinite())
    throw MappingError("the overlay's map <- cloud or map <- base_link pose is not finite");
  if (labels != nullptr && labels->size() != cloud.size())
    throw MappingError("the cloud has " + std::to_string(cloud.size()) + " points but " +
                       std::to_string(labels->size()) + " labels");
  OverlayCounts counts;
  const Eigen::Affine3f map_from_cloud = map_T_cloud.cast<float>();
  const Eigen::Affine3f base_from_cloud = (map_T_base.inverse() * map_T_cloud).cast<float>();
  const float range2 = static_cast<float>(params_.max_range_m * params_.max_range_m);
  const float max_h = static_cast<float>(params_.max_height_m);
  const double inv_res = 1.0 / grid_.resolution;
  Tile* tile = nullptr;
  size_t tile_key = ~size_t{0};
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f q(cloud.xyz[i].x, cloud.xyz[i].y, cloud.xyz[i].z);
    if (!q.allFinite()) {
      ++counts.invalid;
      continue;
    }
    const Eigen::Vector3f b = base_from_cloud * q;
    if (b.head<2>().squaredNorm() > range2 || b.z() > max_h) {
      ++counts.out_of_range;
      continue;
    }
    const Eigen::Vector3f p = map_from_cloud * q;
    const double u = (p.x() - grid_.origin.x()) * inv_res;
    const double v = grid_.height - (p.y() - grid_.origin.y()) * inv_res;
    if (!(u >= 0.0 && u < grid_.width && v >= 0.0 && v < grid_.height)) {
      ++counts.outside;
      continue;
    }
    const int col = static_cast<int>(u), row = static_cast<int>(v);
    const size_t key = tileIndex(col, row);
    if (key != tile_key) {
      tile = tileAt(col, row, true);
      tile_key = key;
    }
    if (tile == nullptr) {
      ++counts.dropped;
      tile_key = ~size_t{0};
      continue;
    }
    const int k = (row % kTileSide) * kTileSide + col % kTileSide;
    OverlayPixel& px = tile->px[k];
    if (!(p.z() < px.z)) {
      ++counts.higher;
      continue;
    }
    if (std::isinf(px.z)) {
      ++known_;
      min_col_ = known_ == 1 ? col : std::min(min_col_, col);
      max_col_ = known_ == 1 ? col : std::max(max_col_, col);
      min_row_ = known_ == 1 ? row : std::min(min_row_, row);
      max_row_ = known_ == 1 ? row : std::max(max_row_, row);
    }
    const cv::Vec3b rgb = cloud.rgb.empty() ? cv::Vec3b(255, 255, 255) : cloud.rgb[i];
    px = OverlayPixel{p.z(), cv::Vec3b(rgb[2], rgb[1], rgb[0]), labels != nullptr ? (*labels)[i] : kNoLabel};
    ++counts.pasted;
  }
  return counts;
}

std::optional<OverlayPixel> OverlayCanvas::at(int col, int row) const {
  if (col < 0 || row < 0 || col >= grid_.width || row >= grid_.height) return std::nullopt;
  const Tile* tile = findTile(col, row);
  if (tile == nullptr) return std::nullopt;
  const int k = (row % kTileSide) * kTileSide + col % kTileSide;
  if (std::isinf(tile->px[k].z)) return std::nullopt;
  return tile->px[k];
}

void OverlayCanvas::forEachKnown(const std::function<void(int, int, const OverlayPixel&)>& visit) const {
  for (size_t i = 0; i < tiles_.size(); ++i) {
    if (!tiles_[i]) continue;
    const int c0 = static_cast<int>(i % tiles_x_) * kTileSide, r0 = static_cast<int>(i / tiles_x_) * kTileSide;
    const Tile& t = *tiles_[i];
    for (int k = 0; k < kTileSide * kTileSide; ++k) {
      if (!std::isinf(t.px[k].z)) visit(c0 + k % kTileSide, r0 + k / kTileSide, t.px[k]);
    }
  }
}

cv::Rect OverlayCanvas::corridor() const {
  if (known_ == 0) return {};
  const int m = static_cast<int>(std::ceil(params_.margin_m / grid_.resolution - 1e-9));
  const cv::Rect box(min_col_ - m, min_row_ - m, max_col_ - min_col_ + 1 + 2 * m, max_row_ - min_row_ + 1 + 2 * m);
  return box & cv::Rect(0, 0, grid_.width, grid_.height);
}

OverlayImage OverlayCanvas::render(const cv::Mat& satellite_bgr, std::optional<cv::Rect> region) const {
  if (satellite_bgr.type() != CV_8UC3 || satellite_bgr.cols != satellite_.width || satellite_bgr.rows != satellite_.height)
    throw MappingError("the satellite image must be CV_8UC3 of the satellite grid's size (" +
                       std::to_string(satellite_.width) + "x" + std::to_string(satellite_.height) + ")");
  const cv::Rect roi = region.value_or(corridor()) & cv::Rect(0, 0, grid_.width, grid_.height);
  OverlayImage out;
  if (roi.empty()) return out;
  // Upsample only the satellite pixels under the region (plus one for the interpolation).
  const cv::Rect sat_roi = cv::Rect(roi.x / factor_ - 1, roi.y / factor_ - 1, roi.width / factor_ + 3,
                                    roi.height / factor_ + 3) & cv::Rect(0, 0, satellite_.width, satellite_.height);
  cv::Mat up;
  cv::resize(satellite_bgr(sat_roi), up, cv::Size(), factor_, factor_, cv::INTER_LINEAR);
  const cv::Rect in_up(roi.x - sat_roi.x * factor_, roi.y - sat_roi.y * factor_, roi.width, roi.height);
  out.bgr = up(in_up);  // a view: a copy would double the largest buffer of a long drive
  out.known = cv::Mat::zeros(roi.size(), CV_8UC1);
  const float a = static_cast<float>(params_.alpha);
  // Only the tiles under the region: a strip of a long drive's overlay touches a few.
  for (int tr = roi.y / kTileSide; tr <= (roi.br().y - 1) / kTileSide; ++tr) {
    for (int tc = roi.x / kTileSide; tc <= (roi.br().x - 1) / kTileSide; ++tc) {
      const Tile* t = tiles_[size_t(tr) * tiles_x_ + tc].get();
      if (t == nullptr) continue;
      const int r0 = std::max(tr * kTileSide, roi.y), r1 = std::min((tr + 1) * kTileSide, roi.br().y);
      const int c0 = std::max(tc * kTileSide, roi.x), c1 = std::min((tc + 1) * kTileSide, roi.br().x);
      for (int row = r0; row < r1; ++row) {
        const int base = (row - tr * kTileSide) * kTileSide - tc * kTileSide;
        cv::Vec3b* dst = out.bgr.ptr<cv::Vec3b>(row - roi.y) - roi.x;
        uchar* known = out.known.ptr<uchar>(row - roi.y) - roi.x;
        for (int col = c0; col < c1; ++col) {
          const int k = base + col;
          const OverlayPixel& px = t->px[k];
          if (std::isinf(px.z)) continue;
          for (int c = 0; c < 3; ++c) dst[col][c] = cv::saturate_cast<uchar>(a * px.bgr[c] + (1.0f - a) * dst[col][c]);
          known[col] = 255;
        }
      }
    }
  }
  out.grid = grid_;
  out.grid.width = roi.width;
  out.grid.height = roi.height;
  out.grid.origin = {grid_.origin.x() + roi.x * grid_.resolution,
                     grid_.origin.y() + (grid_.height - roi.y - roi.height) * grid_.resolution};
  return out;
}

void OverlayCanvas::clear() {
  for (auto& t : tiles_) t.reset();
  tile_count_ = 0;
  known_ = 0;
  max_col_ = max_row_ = -1;
}

namespace {

/// The world file (.pgw) and the bundle YAML (.yaml) beside `png` for an image on `grid`.
void writeGeoreference(const std::filesystem::path& png, const geo::GridGeometry& grid,
                       const std::optional<geo::GeoPoint>& geo_origin) {
  const double res = grid.resolution;
  const double x_ul = grid.origin.x() + 0.5 * res;
  const double y_ul = grid.origin.y() + (grid.height - 0.5) * res;
  auto text = [](const std::string& path, const std::string& body) {
    writeAtomically(path, [&](const std::string& tmp) {
      std::ofstream f(tmp);
      f << body;
      if (!f.flush()) throw MappingError("write failed");
    });
  };
  char buf[512];
  std::snprintf(buf, sizeof(buf), "%.10g\n0\n0\n%.10g\n%.10f\n%.10f\n", res, -res, x_ul, y_ul);
  text(std::filesystem::path(png).replace_extension(".pgw").string(), buf);
  std::string yaml = "# satloc overlay (DESIGN §4 bundle layout): top views on the satellite map. Row 0 = north.\n";
  yaml += "satellite: " + png.filename().string() + "\n";
  std::snprintf(buf, sizeof(buf), "resolution: %.10g          # metres per pixel\norigin: [%.6f, %.6f, 0.0]   # map x, y (m) of the lower-left pixel's lower-left corner\n",
                res, grid.origin.x(), grid.origin.y());
  yaml += buf;
  if (geo_origin) {
    std::snprintf(buf, sizeof(buf), "geo_origin: {lat: %.9f, lon: %.9f, alt: %.3f}   # WGS84 point of map (0, 0)\n",
                  geo_origin->lat, geo_origin->lon, geo_origin->alt);
    yaml += buf;
  }
  text(std::filesystem::path(png).replace_extension(".yaml").string(), yaml);
}

// libpng reports errors by longjmp: each call below sits in a function with only trivial
// locals, which returns false on an error instead of unwinding C++ frames.
bool pngBegin(png_structp png, png_infop info, FILE* f, int width, int height) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_init_io(png, f);
  png_set_compression_level(png, 3);  // the corridor's flat satellite areas compress well even so
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  png_set_bgr(png);
  return true;
}

bool pngRow(png_structp png, const unsigned char* row) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_write_row(png, row);
  return true;
}

bool pngEnd(png_structp png, png_infop info) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_write_end(png, info);
  return true;
}

}  // namespace

void writeOverlay(const std::string& png_path, const OverlayImage& image, const std::optional<geo::GeoPoint>& geo_origin) {
  if (image.bgr.empty()) throw MappingError("cannot write " + png_path + ": the overlay is empty (no frame pasted)");
  const std::filesystem::path png(png_path);
  writeAtomically(png_path, [&](const std::string& tmp) {
    // The temporary name must keep the .png extension for OpenCV to pick the encoder.
    const std::string tmp_png = tmp + ".png";
    if (!cv::imwrite(tmp_png, image.bgr)) throw MappingError("PNG encoding failed");
    std::filesystem::rename(tmp_png, tmp);
  });
  writeGeoreference(png, image.grid, geo_origin);
}

geo::GridGeometry writeOverlay(const std::string& png_path, const OverlayCanvas& canvas, const cv::Mat& satellite_bgr,
                               const std::optional<geo::GeoPoint>& geo_origin, std::optional<cv::Rect> region,
                               int strip_rows) {
  const cv::Rect roi = region.value_or(canvas.corridor()) & cv::Rect(0, 0, canvas.grid().width, canvas.grid().height);
  if (roi.empty()) throw MappingError("cannot write " + png_path + ": the overlay is empty (no frame pasted)");
  if (strip_rows < 1) throw MappingError("cannot write " + png_path + ": strip_rows must be >= 1");
  geo::GridGeometry grid;
  writeAtomically(png_path, [&](const std::string& tmp) {
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (f == nullptr) throw MappingError("cannot open " + tmp + " for writing");
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    bool ok = info != nullptr && pngBegin(png, info, f, roi.width, roi.height);
    try {
      // One strip of rows at a time: the whole corridor of a 2 km drive at 5 cm is ~1 GB.
      for (int y = roi.y; ok && y < roi.br().y; y += strip_rows) {
        const cv::Rect strip(roi.x, y, roi.width, std::min(strip_rows, roi.br().y - y));
        const OverlayImage part = canvas.render(satellite_bgr, strip);
        if (y == roi.y) grid = part.grid;
        for (int r = 0; ok && r < part.bgr.rows; ++r) ok = pngRow(png, part.bgr.ptr<unsigned char>(r));
      }
    } catch (...) {
      png_destroy_write_struct(&png, &info);
      std::fclose(f);
      throw;
    }
    ok = ok && pngEnd(png, info);
    png_destroy_write_struct(&png, &info);
    const bool closed = std::fclose(f) == 0;
    if (!ok || !closed) throw MappingError("PNG encoding or writing failed (disk full?)");
  });
  grid.height = roi.height;
  grid.origin.y() = canvas.grid().origin.y() + (canvas.grid().height - roi.y - roi.height) * canvas.grid().resolution;
  writeGeoreference(png_path, grid, geo_origin);
  return grid;
}

}  // namespace satloc::mapping
