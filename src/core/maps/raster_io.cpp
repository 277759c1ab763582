#include "satloc/maps/raster_io.h"

#include <cpl_conv.h>
#include <cpl_error.h>
#include <gdal_priv.h>
#include <gdal_utils.h>
#include <ogr_spatialref.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <vector>

#include "satloc/maps/map_error.h"

namespace satloc::maps {
namespace {

void registerGdal() {
  static std::once_flag once;
  std::call_once(once, [] {
    GDALAllRegister();
    // Never write .aux.xml side files next to the user's (possibly read-only) images.
    CPLSetConfigOption("GDAL_PAM_ENABLED", "NO");
  });
}

/// Keeps GDAL from printing to stderr; errors are reported through MapError instead.
struct QuietGdal {
  QuietGdal() {
    CPLPushErrorHandler(CPLQuietErrorHandler);
    CPLErrorReset();
  }
  ~QuietGdal() { CPLPopErrorHandler(); }
};

std::string gdalMessage() {
  std::string message = CPLGetLastErrorMsg();
  return message.empty() ? "no detail from GDAL" : message;
}

struct DatasetCloser {
  void operator()(GDALDataset* ds) const { GDALClose(ds); }
};
using DatasetPtr = std::unique_ptr<GDALDataset, DatasetCloser>;

// The formats of a map bundle (DESIGN §4). Any other GDAL driver is refused: a VRT or a
// similar "image" could read other files of the machine or reach out to the network.
const char* const kImageDrivers[] = {"PNG", "JPEG", "GTiff", nullptr};

GDALDataset* openImage(const std::string& file) {
  return static_cast<GDALDataset*>(
      GDALOpenEx(file.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY, kImageDrivers, nullptr, nullptr));
}

DatasetPtr openDataset(const std::string& file, int max_side) {
  registerGdal();
  if (!std::filesystem::is_regular_file(file)) throw MapError(file + ": no such file");
  QuietGdal quiet;
  DatasetPtr ds(openImage(file));
  if (!ds) throw MapError(file + ": not a readable PNG, JPEG or GeoTIFF image (" + gdalMessage() + ")");
  const int w = ds->GetRasterXSize(), h = ds->GetRasterYSize();
  if (w <= 0 || h <= 0) throw MapError(file + ": the image is empty");
  if (w > max_side || h > max_side) {
    std::ostringstream msg;
    msg << file << ": the image is " << w << "x" << h << " pixels, over the limit of " << max_side
        << " a side (max_image_side)";
    throw MapError(msg.str());
  }
  return ds;
}

bool hasGeoreference(GDALDataset* ds) {
  double gt[6];
  const OGRSpatialReference* srs = ds->GetSpatialRef();
  return ds->GetGeoTransform(gt) == CE_None && srs != nullptr && !srs->IsEmpty();
}

cv::Mat readBand(GDALRasterBand* band, const std::string& file) {
  const int w = band->GetXSize(), h = band->GetYSize();
  const bool wide = band->GetRasterDataType() == GDT_UInt16;
  cv::Mat data(h, w, wide ? CV_16UC1 : CV_8UC1);
  QuietGdal quiet;
  if (band->RasterIO(GF_Read, 0, 0, w, h, data.data, w, h, wide ? GDT_UInt16 : GDT_Byte, 0, 0) !=
      CE_None) {
    throw MapError(file + ": corrupt or truncated image data (" + gdalMessage() + ")");
  }
  if (wide) data.convertTo(data, CV_8UC1, 1.0 / 257.0);
  return data;
}

/// Expands a paletted band (e.g. a 1-bit road mask PNG) to three colour planes.
std::vector<cv::Mat> expandPalette(const cv::Mat& index, const GDALColorTable* table) {
  cv::Mat lut(1, 256, CV_8UC3, cv::Scalar::all(0));
  for (int i = 0; i < std::min(256, table->GetColorEntryCount()); ++i) {
    const GDALColorEntry* e = table->GetColorEntry(i);
    lut.at<cv::Vec3b>(0, i) = cv::Vec3b(e->c3, e->c2, e->c1);
  }
  cv::Mat index3, bgr;
  cv::cvtColor(index, index3, cv::COLOR_GRAY2BGR);
  cv::LUT(index3, lut, bgr);
  std::vector<cv::Mat> planes;
  cv::split(bgr, planes);
  return {planes[2], planes[1], planes[0]};  // back to R, G, B order
}

Raster decode(GDALDataset* ds, const std::string& file) {
  const int bands = ds->GetRasterCount();
  if (bands < 1 || bands > 4) {
    throw MapError(file + ": has " + std::to_string(bands) + " bands; 1 to 4 are supported");
  }
  const GDALDataType type = ds->GetRasterBand(1)->GetRasterDataType();
  if (type != GDT_Byte && type != GDT_UInt16) {
    throw MapError(file + ": samples of type " + GDALGetDataTypeName(type) +
                   "; 8-bit and 16-bit unsigned are supported");
  }
  int alpha = 0;  // 1-based index of the alpha band, 0 if none
  for (int b = 1; b <= bands; ++b) {
    if (ds->GetRasterBand(b)->GetColorInterpretation() == GCI_AlphaBand) alpha = b;
  }
  if (alpha == 0 && (bands == 2 || bands == 4)) alpha = bands;

  std::vector<cv::Mat> rgb;
  for (int b = 1; b <= bands; ++b) {
    if (b != alpha) rgb.push_back(readBand(ds->GetRasterBand(b), file));
  }
  const GDALColorTable* palette = ds->GetRasterBand(1)->GetColorTable();
  if (rgb.size() == 1 && palette != nullptr) {
    rgb = expandPalette(rgb[0], palette);
  } else if (rgb.size() == 1) {
    rgb = {rgb[0], rgb[0], rgb[0]};
  }
  Raster raster;
  cv::merge(std::vector<cv::Mat>{rgb[2], rgb[1], rgb[0]}, raster.bgr);

  GDALRasterBand* first = ds->GetRasterBand(1);
  if (alpha > 0) {
    raster.valid = readBand(ds->GetRasterBand(alpha), file) > 0;
  } else if (first->GetMaskFlags() != GMF_ALL_VALID) {
    raster.valid = readBand(first->GetMaskBand(), file) > 0;
  } else {
    raster.valid = cv::Mat(raster.bgr.size(), CV_8UC1, cv::Scalar(255));
  }
  raster.georeferenced = hasGeoreference(ds);
  return raster;
}

OGRSpatialReference traditional(const OGRSpatialReference& srs) {
  OGRSpatialReference copy(srs);
  copy.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  return copy;
}

OGRSpatialReference wgs84() {
  OGRSpatialReference srs;
  srs.SetWellKnownGeogCS("WGS84");
  srs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  return srs;
}

OGRSpatialReference localPlaneSrs(const geo::GeoPoint& origin) {
  OGRSpatialReference srs;
  srs.importFromProj4(localPlaneProj(origin).c_str());
  srs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  return srs;
}

using TransformPtr = std::unique_ptr<OGRCoordinateTransformation>;

TransformPtr makeTransform(const OGRSpatialReference& from, const OGRSpatialReference& to,
                           const std::string& file) {
  TransformPtr t(OGRCreateCoordinateTransformation(&from, &to));
  if (!t) throw MapError(file + ": cannot transform its coordinate system (" + gdalMessage() + ")");
  return t;
}

/// The WGS84 position of the footprint's centre.
geo::GeoPoint footprintCentre(GDALDataset* ds, const OGRSpatialReference& src,
                              const std::string& file) {
  double gt[6];
  ds->GetGeoTransform(gt);
  const double px = ds->GetRasterXSize() / 2.0, py = ds->GetRasterYSize() / 2.0;
  double x = gt[0] + px * gt[1] + py * gt[2], y = gt[3] + px * gt[4] + py * gt[5];
  makeTransform(src, wgs84(), file)->Transform(1, &x, &y);
  return {y, x, 0.0};
}

/// Bounds (xmin, ymin, xmax, ymax) of the footprint in the local plane, snapped outward to
/// multiples of the resolution. 21 points per edge follow the curved edges of the footprint.
cv::Vec4d localBounds(GDALDataset* ds, OGRCoordinateTransformation& to_local,
                      double resolution) {
  double gt[6];
  ds->GetGeoTransform(gt);
  const double w = ds->GetRasterXSize(), h = ds->GetRasterYSize();
  std::vector<double> xs, ys;
  for (int i = 0; i <= 20; ++i) {
    const double s = i / 20.0;
    for (const auto& p : {cv::Point2d(s * w, 0), cv::Point2d(s * w, h), cv::Point2d(0, s * h),
                          cv::Point2d(w, s * h)}) {
      xs.push_back(gt[0] + p.x * gt[1] + p.y * gt[2]);
      ys.push_back(gt[3] + p.x * gt[4] + p.y * gt[5]);
    }
  }
  to_local.Transform(static_cast<int>(xs.size()), xs.data(), ys.data());
  const auto [xmin, xmax] = std::minmax_element(xs.begin(), xs.end());
  const auto [ymin, ymax] = std::minmax_element(ys.begin(), ys.end());
  return {std::floor(*xmin / resolution) * resolution, std::floor(*ymin / resolution) * resolution,
          std::ceil(*xmax / resolution) * resolution, std::ceil(*ymax / resolution) * resolution};
}

std::string num(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

/// Runs gdalwarp in memory onto the local plane with the given bounds and size.
Raster runWarp(GDALDataset* ds, const geo::GeoPoint& origin, const geo::GridGeometry& grid,
               const char* resampling, const std::string& file) {
  const double x1 = grid.origin.x() + grid.width * grid.resolution;
  const double y1 = grid.origin.y() + grid.height * grid.resolution;
  std::vector<std::string> args = {"-of", "MEM", "-t_srs", localPlaneProj(origin),
                                   "-te", num(grid.origin.x()), num(grid.origin.y()), num(x1),
                                   num(y1), "-ts", std::to_string(grid.width),
                                   std::to_string(grid.height), "-r", resampling, "-dstalpha"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  QuietGdal quiet;
  GDALWarpAppOptions* options = GDALWarpAppOptionsNew(argv.data(), nullptr);
  GDALDatasetH source = ds;
  int usage_error = 0;
  DatasetPtr out(static_cast<GDALDataset*>(GDALWarp("", nullptr, 1, &source, options, &usage_error)));
  GDALWarpAppOptionsFree(options);
  if (!out) throw MapError(file + ": resampling onto the map grid failed (" + gdalMessage() + ")");
  Raster raster = decode(out.get(), file);
  raster.georeferenced = true;
  return raster;
}

void checkGridSize(const geo::GridGeometry& grid, int max_side, const std::string& file) {
  if (grid.width > max_side || grid.height > max_side || grid.width <= 0 || grid.height <= 0) {
    std::ostringstream msg;
    msg << file << ": at " << grid.resolution << " m/px the map would be " << grid.width << "x"
        << grid.height << " pixels, outside 1.." << max_side << " a side (max_image_side)";
    throw MapError(msg.str());
  }
}

}  // namespace

std::string localPlaneProj(const geo::GeoPoint& origin) {
  return "+proj=ortho +lat_0=" + num(origin.lat) + " +lon_0=" + num(origin.lon) +
         " +x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs";
}

Raster readRaster(const std::string& file, int max_side) {
  DatasetPtr ds = openDataset(file, max_side);
  return decode(ds.get(), file);
}

bool isGeoreferenced(const std::string& file) {
  registerGdal();
  QuietGdal quiet;
  DatasetPtr ds(openImage(file));
  return ds && hasGeoreference(ds.get());
}

LocalRaster warpToLocalGrid(const std::string& file, double resolution,
                            const std::optional<geo::GeoPoint>& geo_origin, int max_side) {
  DatasetPtr ds = openDataset(file, max_side);
  if (!hasGeoreference(ds.get())) throw MapError(file + ": has no georeference to resample from");
  const OGRSpatialReference src = traditional(*ds->GetSpatialRef());
  LocalRaster out;
  out.geo_origin = geo_origin ? *geo_origin : footprintCentre(ds.get(), src, file);
  const TransformPtr to_local = makeTransform(src, localPlaneSrs(out.geo_origin), file);
  const cv::Vec4d b = localBounds(ds.get(), *to_local, resolution);
  out.grid.resolution = resolution;
  out.grid.origin = {b[0], b[1]};
  out.grid.width = static_cast<int>(std::lround((b[2] - b[0]) / resolution));
  out.grid.height = static_cast<int>(std::lround((b[3] - b[1]) / resolution));
  checkGridSize(out.grid, max_side, file);
  out.raster = runWarp(ds.get(), out.geo_origin, out.grid, "bilinear", file);
  return out;
}

Raster warpOntoGrid(const std::string& file, const geo::GridGeometry& grid,
                    const geo::GeoPoint& geo_origin, int max_side) {
  DatasetPtr ds = openDataset(file, max_side);
  if (!hasGeoreference(ds.get())) throw MapError(file + ": has no georeference to resample from");
  checkGridSize(grid, max_side, file);
  return runWarp(ds.get(), geo_origin, grid, "near", file);
}

}  // namespace satloc::maps
