// The real SpaceNet Vegas tile (lat/lon pixels, not square) resampled onto the map grid:
// its road vertices must land where GDAL's own georeference puts them, on the same content.
#include <gtest/gtest.h>
#include <gdal_priv.h>
#include <ogr_spatialref.h>
#include <ogrsf_frmts.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "satloc/maps/map_bundle.h"
#include "satloc/maps/raster_io.h"

namespace fs = std::filesystem;
using satloc::geo::GeoPoint;

namespace {

const std::string kTile = std::string(SATLOC_SHARED_DATA) +
                          "/spacenet_vegas_img0/RGB-PanSharpen_AOI_2_Vegas_img0.tif";
const std::string kRoads = std::string(SATLOC_SHARED_DATA) + "/spacenet_vegas_img0/AOI_2_Vegas_img0.geojson";

/// Road vertices (lon, lat) of the tile's GeoJSON, read with OGR.
std::vector<cv::Point2d> roadVertices() {
  GDALAllRegister();
  std::unique_ptr<GDALDataset> ds(
      static_cast<GDALDataset*>(GDALOpenEx(kRoads.c_str(), GDAL_OF_VECTOR, nullptr, nullptr, nullptr)));
  std::vector<cv::Point2d> out;
  if (!ds) return out;
  for (auto&& feature : ds->GetLayer(0)) {
    const OGRLineString* line = feature->GetGeometryRef()->toLineString();
    for (int i = 0; i < line->getNumPoints(); ++i) out.emplace_back(line->getX(i), line->getY(i));
  }
  return out;
}

double bilinearGrey(const cv::Mat& grey, double u, double v) {
  cv::Mat patch;
  cv::getRectSubPix(grey, {1, 1}, cv::Point2f(static_cast<float>(u), static_cast<float>(v)), patch, CV_32F);
  return patch.at<float>(0, 0);
}

class VegasTile : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(kTile) || !fs::exists(kRoads)) GTEST_SKIP() << "shared data missing: " << kTile;
    dir_ = fs::temp_directory_path() / ("satloc_vegas_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    std::ofstream(dir_ / "map.yaml") << "satellite: " << kTile << "\nresolution: 0.25\n";
    bundle_ = satloc::maps::loadMapBundle(dir_.string());
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  fs::path dir_;
  satloc::maps::MapBundle bundle_;
};

}  // namespace

TEST_F(VegasTile, ResamplesToSquarePixelsOverTheFootprint) {
  // 1300 px of 2.7e-6 deg at lat 36.2389: the prime-vertical and meridian radii of
  // curvature give 315.5 m east-west and 389.5 m north-south (0.243 x 0.300 m pixels).
  const double a = 6378137.0, e2 = 0.00669437999014, lat = 36.2389 * M_PI / 180.0;
  const double w = 1 - e2 * std::sin(lat) * std::sin(lat), span = 1300 * 2.7e-6 * M_PI / 180.0;
  const double east = a / std::sqrt(w) * std::cos(lat) * span, north = a * (1 - e2) / std::pow(w, 1.5) * span;
  EXPECT_NEAR(bundle_.grid.width * 0.25, east, 1.0);
  EXPECT_NEAR(bundle_.grid.height * 0.25, north, 1.0);
  EXPECT_NEAR(bundle_.geo_origin.lat, 36.23886, 1e-4);
  EXPECT_NEAR(bundle_.geo_origin.lon, -115.16887, 1e-4);
  // The origin is snapped to the resolution, and the footprint centre is near map (0, 0).
  EXPECT_NEAR(std::remainder(bundle_.grid.origin.x(), 0.25), 0.0, 1e-9);
  const Eigen::Vector2d centre = bundle_.grid.pixelToMap({bundle_.grid.width / 2.0, bundle_.grid.height / 2.0});
  EXPECT_LT(centre.norm(), 1.0);
  // Most of the grid is inside the tile's footprint.
  EXPECT_GT(cv::countNonZero(bundle_.satellite_valid), 0.95 * bundle_.grid.width * bundle_.grid.height);
}

TEST_F(VegasTile, RoadVerticesAgreeWithGdalWithinHalfAPixel) {
  const std::vector<cv::Point2d> vertices = roadVertices();
  ASSERT_GT(vertices.size(), 50u);
  OGRSpatialReference wgs, local;
  wgs.SetWellKnownGeogCS("WGS84");
  wgs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  local.importFromProj4(satloc::maps::localPlaneProj(bundle_.geo_origin).c_str());
  local.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  std::unique_ptr<OGRCoordinateTransformation> to_local(OGRCreateCoordinateTransformation(&wgs, &local));
  const satloc::geo::LocalFrame frame(bundle_.geo_origin);
  const auto& g = bundle_.grid;
  double worst = 0.0;
  for (const auto& lonlat : vertices) {
    const Eigen::Vector3d xyz = frame.toMap({lonlat.y, lonlat.x, 0.0});
    const Eigen::Vector2d ours = g.mapToPixel(xyz.head<2>());
    double x = lonlat.x, y = lonlat.y;
    ASSERT_TRUE(to_local->Transform(1, &x, &y));
    // GDAL's geotransform of the warped grid: (x0, res, 0, y0 + H res, 0, -res), corner-based.
    const Eigen::Vector2d theirs((x - g.origin.x()) / g.resolution - 0.5,
                                 (g.origin.y() + g.height * g.resolution - y) / g.resolution - 0.5);
    worst = std::max(worst, (ours - theirs).norm());
  }
  EXPECT_LT(worst, 0.5);
}

TEST_F(VegasTile, ContentLandsWhereTheCoordinatesSay) {
  const satloc::maps::Raster original = satloc::maps::readRaster(kTile, 20000);
  cv::Mat grey_src, grey_map;
  cv::cvtColor(original.bgr, grey_src, cv::COLOR_BGR2GRAY);
  cv::cvtColor(bundle_.satellite, grey_map, cv::COLOR_BGR2GRAY);
  cv::GaussianBlur(grey_src, grey_src, {0, 0}, 2.0);  // compare at a common, coarser scale
  cv::GaussianBlur(grey_map, grey_map, {0, 0}, 2.0);
  const double gt[6] = {-115.1706276, 2.7e-06, 0.0, 36.2406177, 0.0, -2.7000000769233496e-06};
  const satloc::geo::LocalFrame frame(bundle_.geo_origin);
  double err = 0.0, err_shifted = 0.0;
  int n = 0;
  for (const auto& lonlat : roadVertices()) {
    const double u_src = (lonlat.x - gt[0]) / gt[1] - 0.5, v_src = (lonlat.y - gt[3]) / gt[5] - 0.5;
    if (u_src < 10 || v_src < 10 || u_src > 1290 || v_src > 1250) continue;  // logo strip at the bottom
    const Eigen::Vector2d uv = bundle_.grid.mapToPixel(frame.toMap({lonlat.y, lonlat.x, 0.0}).head<2>());
    const double ref = bilinearGrey(grey_src, u_src, v_src);
    err += std::abs(bilinearGrey(grey_map, uv.x(), uv.y()) - ref);
    err_shifted += std::abs(bilinearGrey(grey_map, uv.x() + 4.0, uv.y()) - ref);
    ++n;
  }
  ASSERT_GT(n, 50);
  err /= n;
  err_shifted /= n;
  EXPECT_LT(err, 4.0) << "mean |grey difference| at the road vertices";
  EXPECT_GT(err_shifted, 2.0 * err) << "a 4 px misplacement must show";
}

// The Python tool (maps import-geotiff, run at build time into the fixtures) and the C++
// loader resample the same tile onto the same grid, with the same content.
TEST_F(VegasTile, PythonImportAgreesWithCppResampling) {
  const std::string imported = std::string(SATLOC_FIXTURES) + "/vegas";
  if (!fs::exists(imported + "/map.yaml")) GTEST_SKIP() << "fixture missing: " << imported;
  const satloc::maps::MapBundle py = satloc::maps::loadMapBundle(imported);
  EXPECT_EQ(py.grid.width, bundle_.grid.width);
  EXPECT_EQ(py.grid.height, bundle_.grid.height);
  EXPECT_NEAR((py.grid.origin - bundle_.grid.origin).norm(), 0.0, 1e-6);
  EXPECT_NEAR(py.geo_origin.lat, bundle_.geo_origin.lat, 1e-9);
  EXPECT_NEAR(py.geo_origin.lon, bundle_.geo_origin.lon, 1e-9);
  ASSERT_EQ(py.satellite.size(), bundle_.satellite.size());
  cv::Mat diff;
  cv::absdiff(py.satellite, bundle_.satellite, diff);
  EXPECT_LE(cv::mean(diff, bundle_.satellite_valid)[0], 1.0);
  EXPECT_TRUE(py.hasRoad());
}
