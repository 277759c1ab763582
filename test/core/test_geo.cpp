// Known answers for the map frame (ENU about geo_origin) and the pixel <-> map convention.
#include <gtest/gtest.h>

#include <cmath>

#include "satloc/geo/grid_geometry.h"
#include "satloc/geo/local_frame.h"

using satloc::geo::GeoPoint;
using satloc::geo::GridGeometry;
using satloc::geo::LocalFrame;

namespace {

constexpr double kA = 6378137.0;                  // WGS84 semi-major axis
constexpr double kF = 1.0 / 298.257223563;        // WGS84 flattening
constexpr double kE2 = kF * (2.0 - kF);
constexpr double kDeg = M_PI / 180.0;

// Textbook geodetic -> ECEF, independent of GeographicLib.
Eigen::Vector3d ecef(double lat, double lon, double alt) {
  const double n = kA / std::sqrt(1.0 - kE2 * std::sin(lat * kDeg) * std::sin(lat * kDeg));
  return {(n + alt) * std::cos(lat * kDeg) * std::cos(lon * kDeg),
          (n + alt) * std::cos(lat * kDeg) * std::sin(lon * kDeg),
          (n * (1.0 - kE2) + alt) * std::sin(lat * kDeg)};
}

// ECEF difference rotated into east, north, up at (lat0, lon0).
Eigen::Vector3d enu(const GeoPoint& o, const GeoPoint& p) {
  const Eigen::Vector3d d = ecef(p.lat, p.lon, p.alt) - ecef(o.lat, o.lon, o.alt);
  const double sl = std::sin(o.lat * kDeg), cl = std::cos(o.lat * kDeg);
  const double so = std::sin(o.lon * kDeg), co = std::cos(o.lon * kDeg);
  return {-so * d.x() + co * d.y(), -sl * co * d.x() - sl * so * d.y() + cl * d.z(),
          cl * co * d.x() + cl * so * d.y() + sl * d.z()};
}

}  // namespace

TEST(LocalFrame, OriginMapsToZero) {
  const LocalFrame frame({40.52, -74.46, 30.0});
  EXPECT_LT(frame.toMap({40.52, -74.46, 30.0}).norm(), 1e-9);
}

TEST(LocalFrame, AgreesWithTextbookEnu) {
  const GeoPoint origin{40.52, -74.46, 0.0};
  const LocalFrame frame(origin);
  for (const GeoPoint& p : {GeoPoint{40.53, -74.46, 0.0}, GeoPoint{40.52, -74.44, 0.0},
                            GeoPoint{40.51, -74.47, 12.0}, GeoPoint{36.2388, -115.169, 600.0}}) {
    const Eigen::Vector3d expected = enu(origin, p);
    EXPECT_LT((frame.toMap(p) - expected).norm(), 1e-6) << p.lat << " " << p.lon;
  }
}

TEST(LocalFrame, OneThousandthDegreeEastAtTheEquator) {
  const LocalFrame frame({0.0, 0.0, 0.0});
  const Eigen::Vector3d xyz = frame.toMap({0.0, 0.001, 0.0});
  EXPECT_NEAR(xyz.x(), kA * std::sin(0.001 * kDeg), 1e-6);  // 111.3195 m
  EXPECT_NEAR(xyz.y(), 0.0, 1e-9);
  EXPECT_NEAR(xyz.z(), -kA * (1.0 - std::cos(0.001 * kDeg)), 1e-6);
}

TEST(LocalFrame, RoundTripBelowAMillimetre) {
  const LocalFrame frame({36.2388, -115.169, 610.0});
  for (const Eigen::Vector3d& xyz : {Eigen::Vector3d(1500.0, -800.0, 3.0),
                                     Eigen::Vector3d(-2.5, 0.25, 0.0),
                                     Eigen::Vector3d(-10000.0, 20000.0, -50.0)}) {
    EXPECT_LT((frame.toMap(frame.toGeo(xyz)) - xyz).norm(), 1e-3);
  }
}

TEST(GridGeometry, LowerLeftPixelCentreIsHalfACellFromTheOrigin) {
  GridGeometry grid;
  grid.width = 40;
  grid.height = 30;
  grid.resolution = 0.25;
  grid.origin = {100.0, -50.0};
  // Bottom-left pixel: column 0, row height-1.
  const Eigen::Vector2d ll = grid.pixelToMap({0.0, 29.0});
  EXPECT_DOUBLE_EQ(ll.x(), 100.125);
  EXPECT_DOUBLE_EQ(ll.y(), -49.875);
  // Top-left pixel is the northernmost row.
  const Eigen::Vector2d tl = grid.pixelToMap({0.0, 0.0});
  EXPECT_DOUBLE_EQ(tl.y(), -50.0 + 29.5 * 0.25);
  // The top-right corner of the image.
  const Eigen::Vector2d tr = grid.pixelToMap({39.5, -0.5});
  EXPECT_DOUBLE_EQ(tr.x(), 110.0);
  EXPECT_DOUBLE_EQ(tr.y(), -42.5);
}

TEST(GridGeometry, MapToPixelInvertsPixelToMap) {
  GridGeometry grid;
  grid.width = 1256;
  grid.height = 1557;
  grid.resolution = 0.25;
  grid.origin = {-157.25, -194.5};
  for (const Eigen::Vector2d& uv : {Eigen::Vector2d(0, 0), Eigen::Vector2d(12.3, 1500.7),
                                    Eigen::Vector2d(-0.5, 1556.5)}) {
    EXPECT_LT((grid.mapToPixel(grid.pixelToMap(uv)) - uv).norm(), 1e-9);
  }
  EXPECT_TRUE(grid.contains({-0.5, -0.5}));
  EXPECT_FALSE(grid.contains({1255.5, 3.0}));
  EXPECT_FALSE(grid.contains({3.0, -0.6}));
}
