// Known-answer tests of the simulator's cast shadows (satloc::sim::ShadowCasters and the
// renderers' use of them).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "satloc/sim/renderer.h"

using namespace satloc::sim;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::Vector3f;

namespace {

constexpr double kRes = 0.25;    // m/px of the ortho renders
constexpr double kExtent = 40.0;  // they cover [-kExtent, kExtent]^2
constexpr int kPixels = static_cast<int>(2 * kExtent / kRes);
constexpr double kDeg = M_PI / 180.0;

Primitive box(const Vector3d& centre, const Vector3d& half, double yaw, Material material = Material::kFacade) {
  Primitive p;
  p.centre = centre;
  p.half = half;
  p.set_yaw(yaw);
  p.material = material;
  p.colour = Vector3f(0.5f, 0.4f, 0.3f);
  return p;
}

Lighting light(double elevation_deg, double azimuth_deg, bool shadows = true, double ambient = 0.42) {
  Lighting l;
  l.sun_elevation_rad = elevation_deg * kDeg;
  l.sun_azimuth_rad = azimuth_deg * kDeg;
  l.shadows = shadows;
  l.ambient = ambient;
  return l;
}

Scene flat_world(std::vector<Primitive> solids, const Lighting& l) {
  return Scene(RoadNetwork({}), Terrain(), std::move(solids), 7, l);
}

/// One sample per pixel, at its centre: pixel (row, col) shows map point centre(row, col).
OrthoImages top_view(const Scene& scene, const std::vector<Primitive>& extra = {}, const Lighting* l = nullptr) {
  return render_ortho(scene, extra, -kExtent, -kExtent, kPixels, kPixels, kRes, 1, l);
}

Vector2d centre(int row, int col) { return {-kExtent + (col + 0.5) * kRes, kExtent - (row + 0.5) * kRes}; }

/// The pixel holding map point p.
bool pixel_of(const Vector2d& p, int* row, int* col) {
  *col = static_cast<int>(std::floor((p.x() + kExtent) / kRes));
  *row = static_cast<int>(std::floor((kExtent - p.y()) / kRes));
  return *row >= 0 && *col >= 0 && *row < kPixels && *col < kPixels;
}

/// Brightness of pixel (row, col) of `with` relative to `without` (the same albedo).
double ratio(const OrthoImages& with, const OrthoImages& without, int row, int col) {
  const cv::Vec3f a = with.rgb.at<cv::Vec3f>(row, col), b = without.rgb.at<cv::Vec3f>(row, col);
  return (a[0] + a[1] + a[2]) / (b[0] + b[1] + b[2]);
}

/// Flat ground in shadow against in the sun: sky only, against sky and sun.
double shadow_ratio(double elevation_deg, double ambient = 0.42) {
  return ambient / (ambient + 0.78 * std::sin(elevation_deg * kDeg));
}

struct SunCase {
  double elevation_deg, azimuth_deg, height_m;
};

}  // namespace

// A box of height h on flat ground, one face toward the sun: its shadow on the ground
// runs h / tan(elevation) from that box's far edge, away from the sun, as wide as the
// box; nothing is shadowed on the sun's side.
TEST(SimShadows, BoxShadowOnFlatGroundHasLengthHOverTanElevationAwayFromTheSun) {
  for (const SunCase& c : {SunCase{50.0, 30.0, 8.0}, SunCase{35.0, 200.0, 6.0}, SunCase{65.0, 290.0, 12.0},
                           SunCase{25.0, 135.0, 5.0}}) {
    SCOPED_TRACE("elevation " + std::to_string(c.elevation_deg) + " azimuth " + std::to_string(c.azimuth_deg));
    const double a = c.azimuth_deg * kDeg, h = c.height_m;
    const Vector3d half(3.0, 2.0, h / 2);
    const Primitive b = box(Vector3d(0, 0, h / 2), half, a);  // its +x face looks at the sun
    const OrthoImages on = top_view(flat_world({b}, light(c.elevation_deg, c.azimuth_deg)));
    const OrthoImages off = top_view(flat_world({b}, light(c.elevation_deg, c.azimuth_deg, false)));
    const Vector2d toward(std::cos(a), std::sin(a)), side(-std::sin(a), std::cos(a));
    auto shadowed = [&](const Vector2d& p) {
      int r, col;
      EXPECT_TRUE(pixel_of(p, &r, &col));
      return ratio(on, off, r, col) < 0.99;
    };
    // Along the box's axis away from the sun: the last shadowed point.
    double last = 0.0;
    for (double s = half.x() + 0.01; s < kExtent - 1.0; s += 0.01)
      if (shadowed(-s * toward)) last = s;
    const double expected = h / std::tan(c.elevation_deg * kDeg);
    EXPECT_NEAR(last - half.x(), expected, kRes);
    // Away from the sun only, and as wide as the box.
    for (double s = half.x() + 0.3; s < half.x() + 10.0; s += 0.1) EXPECT_FALSE(shadowed(s * toward));
    const double mid = half.x() + expected / 2;
    EXPECT_TRUE(shadowed(-mid * toward + (half.y() - kRes) * side));
    EXPECT_TRUE(shadowed(-mid * toward - (half.y() - kRes) * side));
    EXPECT_FALSE(shadowed(-mid * toward + (half.y() + kRes) * side));
    EXPECT_FALSE(shadowed(-mid * toward - (half.y() + kRes) * side));
    // The shadow's centroid lies at azimuth a + 180 deg.
    Vector2d sum(0, 0);
    for (int r = 0; r < kPixels; ++r)
      for (int col = 0; col < kPixels; ++col)
        if (ratio(on, off, r, col) < 0.99) sum += centre(r, col);
    const double direction = std::atan2(sum.y(), sum.x());
    EXPECT_NEAR(std::remainder(direction - (a + M_PI), 2 * M_PI), 0.0, 0.5 * kDeg);
  }
}

// In shadow the ground gets the sky light only (albedo x ambient); in the sun, sky and sun.
TEST(SimShadows, ShadowedGroundGetsTheAmbientTermOnly) {
  const double ambient = 0.3, elevation = 40.0;
  const Scene scene = flat_world({box(Vector3d(0, 0, 5), Vector3d(3, 3, 5), 0.0)}, light(elevation, 0.0, true, ambient));
  const OrthoImages o = top_view(scene);
  // The sun is due east: (-10, 0) is in shadow (10 m / tan 40 deg = 11.9 m from x = -3),
  // (-20, 0) and (10, 0) are not.
  const std::pair<Vector2d, double> cases[] = {{{-10.0, 0.0}, ambient},
                                               {{-20.0, 0.0}, ambient + 0.78 * std::sin(elevation * kDeg)},
                                               {{10.0, 0.0}, ambient + 0.78 * std::sin(elevation * kDeg)}};
  for (const auto& [p, irradiance] : cases) {
    int r, c;
    ASSERT_TRUE(pixel_of(p + Vector2d(0.01, 0.01), &r, &c));
    const Vector2d x = centre(r, c);
    const Vector3f albedo = scene.ground(x.x(), x.y(), kRes).albedo;
    const cv::Vec3f got = o.rgb.at<cv::Vec3f>(r, c);
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(got[ch], albedo[ch] * irradiance, 1e-5 * albedo[ch]);
  }
}

// With lighting.shadows false the solids cast nothing: the ground is that of a world
// without them, in the top view and in a camera image.
TEST(SimShadows, NoShadowWhenShadowsAreOff) {
  const std::vector<Primitive> solids = {box(Vector3d(0, 0, 5), Vector3d(3, 3, 5), 0.4),
                                         box(Vector3d(-8, 6, 1), Vector3d(2, 1, 1), 1.0, Material::kPaint)};
  const OrthoImages with = top_view(flat_world(solids, light(30.0, 20.0, false)));
  const OrthoImages without = top_view(flat_world({}, light(30.0, 20.0, false)));
  const OrthoImages shadowed = top_view(flat_world(solids, light(30.0, 20.0, true)));
  int ground = 0, differ = 0;
  for (int r = 0; r < kPixels; ++r)
    for (int c = 0; c < kPixels; ++c) {
      const Vector2d p = centre(r, c);
      bool under = false;  // a pixel that shows a solid's top
      for (const Primitive& s : solids)
        under = under || (local_point(s, Vector3d(p.x(), p.y(), 0)).head<2>().cwiseAbs() - s.half.head<2>()).maxCoeff() < 0;
      if (under) continue;
      ++ground;
      EXPECT_EQ(with.rgb.at<cv::Vec3f>(r, c), without.rgb.at<cv::Vec3f>(r, c));
      differ += ratio(shadowed, without, r, c) < 0.99;
    }
  EXPECT_GT(ground, kPixels * kPixels / 2);
  EXPECT_GT(differ, 1000);  // the same solids with shadows on do shadow the ground
}

// Solids shadow each other, and the objects of an instant (a capture's cars) cast
// shadows like the scene's: the roof of a low box in a tall box's shadow gets the sky only.
TEST(SimShadows, SolidsAndExtraObjectsShadowEachOther) {
  const double elevation = 45.0;
  const Primitive tall = box(Vector3d(0, 0, 5), Vector3d(2, 2, 5), 0.0);
  const Primitive low_shaded = box(Vector3d(-5, 0, 0.5), Vector3d(1, 1, 0.5), 0.0, Material::kPaint);
  const Primitive low_lit = box(Vector3d(0, 8, 0.5), Vector3d(1, 1, 0.5), 0.0, Material::kPaint);
  const Primitive car = box(Vector3d(0, -20, 1), Vector3d(2, 1, 1), 0.0, Material::kPaint);
  const Scene on = flat_world({tall, low_shaded, low_lit}, light(elevation, 0.0));
  const Scene off = flat_world({tall, low_shaded, low_lit}, light(elevation, 0.0, false));
  const OrthoImages a = top_view(on, {car}), b = top_view(off, {car});
  int r, c;
  ASSERT_TRUE(pixel_of({-5.1, 0.1}, &r, &c));
  EXPECT_NEAR(ratio(a, b, r, c), shadow_ratio(elevation), 1e-5);
  ASSERT_TRUE(pixel_of({0.1, 8.1}, &r, &c));
  EXPECT_NEAR(ratio(a, b, r, c), 1.0, 1e-6);
  // The car's shadow: 2 m high, so 2 m west of its west edge (x = -2) at 45 deg.
  ASSERT_TRUE(pixel_of({-3.0, -20.1}, &r, &c));
  EXPECT_NEAR(ratio(a, b, r, c), shadow_ratio(elevation), 1e-5);
  ASSERT_TRUE(pixel_of({-4.5, -20.1}, &r, &c));
  EXPECT_NEAR(ratio(a, b, r, c), 1.0, 1e-6);
}

// A capture at another time of day (render_ortho's lighting): the shadow follows its sun.
TEST(SimShadows, OrthoWithAnotherSunCastsAlongThatSun) {
  const Primitive b = box(Vector3d(0, 0, 3), Vector3d(2, 2, 3), 0.0);
  const Scene scene = flat_world({b}, light(50.0, 0.0));  // the drive's sun: east
  const Lighting noon = light(45.0, 90.0), noon_off = light(45.0, 90.0, false);
  const OrthoImages a = top_view(scene, {}, &noon), o = top_view(scene, {}, &noon_off);
  int r, c;
  ASSERT_TRUE(pixel_of({0.1, -4.0}, &r, &c));  // south of the box: in the shadow of a sun in the north
  EXPECT_NEAR(ratio(a, o, r, c), shadow_ratio(45.0), 1e-5);
  ASSERT_TRUE(pixel_of({-4.0, 0.1}, &r, &c));  // west: the drive's shadow, not this capture's
  EXPECT_NEAR(ratio(a, o, r, c), 1.0, 1e-6);
}

// A moving object (render_view's dynamic list) shadows the ground in a camera image:
// the pixel that sees the ground point under the box's centre along the sun ray is darker
// by the shadow's ratio (in linear light), its neighbours outside the shadow unchanged.
TEST(SimShadows, MovingObjectShadowsTheGroundInTheCameraImage) {
  // The sun in the north: the shadow lies south of the box, beside it as the camera sees it.
  const double elevation = 30.0, azimuth = 90.0;
  const Scene scene = flat_world({}, light(elevation, azimuth));
  const Primitive moving = box(Vector3d(15, 0, 0.8), Vector3d(2, 0.5, 0.8), 0.0, Material::kPaint);
  CameraModel cam;
  cam.width = 320, cam.height = 240, cam.fx = cam.fy = 250, cam.cx = 159.5, cam.cy = 119.5;
  Eigen::Matrix3d base_R_optical;
  base_R_optical << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = base_R_optical;  // looking east
  T.translation() = Vector3d(0, 0, 1.7);
  SensorModel quiet;
  quiet.noise_sigma = 0.0, quiet.vignetting = 0.0;
  const ViewImages with = render_view(scene, {moving}, cam, T, quiet, RenderSettings());
  const ViewImages without = render_view(scene, {}, cam, T, quiet, RenderSettings());
  const Vector3d sun = light(elevation, azimuth).sun_direction();
  auto pixel = [&](const Vector3d& x) {
    const Vector3d q = T.inverse() * x;
    return cv::Point(static_cast<int>(std::lround(cam.fx * q.x() / q.z() + cam.cx)),
                     static_cast<int>(std::lround(cam.fy * q.y() / q.z() + cam.cy)));
  };
  const Vector3d in_shadow = moving.centre - sun * (moving.centre.z() / sun.z());
  const cv::Point p = pixel(in_shadow);
  ASSERT_TRUE(p.x >= 0 && p.y >= 0 && p.x < cam.width && p.y < cam.height);
  ASSERT_NEAR(with.depth.at<float>(p), without.depth.at<float>(p), 1e-4);  // the ground, not the box
  const cv::Vec3b a = with.rgb.at<cv::Vec3b>(p), b = without.rgb.at<cv::Vec3b>(p);
  // The haze (1 - exp(-distance / 1200 m) of the way to its colour) is not shadowed.
  const double haze = 1.0 - std::exp(-(in_shadow - T.translation()).norm() / RenderSettings().haze_m);
  const double haze_colour[3] = {0.70, 0.74, 0.80};
  for (int ch = 0; ch < 3; ++ch) {
    const double lit = (std::pow(b[ch] / 255.0, 2.2) - haze * haze_colour[ch]) / (1.0 - haze);
    const double expected_linear = lit * shadow_ratio(elevation) * (1.0 - haze) + haze * haze_colour[ch];
    EXPECT_NEAR(a[ch], 255.0 * std::pow(expected_linear, 1 / 2.2), 1.5);
    EXPECT_LT(a[ch], 0.85 * b[ch]);  // clearly darker: 0.52 in linear light
  }
  // Far from the box's shadow the image is the same.
  const cv::Point q = pixel(Vector3d(15, 8, 0));
  EXPECT_EQ(with.rgb.at<cv::Vec3b>(q), without.rgb.at<cv::Vec3b>(q));
}

// The casters' grid lists every solid that can shadow a point: on hills, at a low sun, the
// shadows it finds are those of a test of every solid.
TEST(SimShadows, GridFindsWhatTestingEverySolidFinds) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Terrain hills(8.0, 150.0, 11u);
  std::vector<Primitive> solids;
  for (int i = 0; i < 300; ++i) {
    const double x = -150 + 300 * u(rng), y = -150 + 300 * u(rng), z = hills.height(x, y);
    const Vector3d half(0.3 + 6 * u(rng), 0.3 + 4 * u(rng), 0.5 + 6 * u(rng));
    Primitive p = box(Vector3d(x, y, z + half.z() * (0.5 + u(rng))), half, 6.3 * u(rng));
    p.shape = static_cast<Shape>(i % 3);
    if (p.shape == Shape::kCylinder) p.half.y() = p.half.x();
    solids.push_back(p);
  }
  for (double elevation : {12.0, 40.0, 80.0}) {
    const Vector3d sun = light(elevation, 250.0).sun_direction();
    const ShadowCasters casters(solids, hills, sun);
    int shadowed = 0;
    for (int k = 0; k < 40000; ++k) {
      const double x = -200 + 400 * u(rng), y = -200 + 400 * u(rng);
      // Ground points and points up to 8 m above it (on the solids' faces, say).
      const Vector3d p(x, y, hills.height(x, y) + (k % 2 ? 0.0 : 8.0 * u(rng)));
      bool any = false;
      for (const Primitive& s : solids) {
        double t;
        Vector3d n;
        any = any || intersect(s, p, sun, 1e-4, 1e300, &t, &n);
      }
      ASSERT_EQ(casters.blocked(p, nullptr), any) << "point " << p.transpose() << " elevation " << elevation;
      shadowed += any;
    }
    EXPECT_GT(shadowed, 400) << "elevation " << elevation;  // the test sees shadows at all
  }
}
