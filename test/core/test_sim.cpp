// Known-answer tests of the simulator's renderer (satloc::sim).
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "satloc/sim/noise.h"
#include "satloc/sim/renderer.h"

using namespace satloc::sim;

namespace {

constexpr double kF = 204.25;  // BumbleBee2 focal length scaled to 256 x 192
constexpr double kB = 0.12;
constexpr double kH = 1.7;

CameraModel small_camera() {
  CameraModel c;
  c.width = 256;
  c.height = 192;
  c.fx = c.fy = kF;
  c.cx = 127.5;
  c.cy = 95.5;
  return c;
}

Road straight_road() {
  Road r;
  for (int i = 0; i <= 60; ++i) r.points.emplace_back(-100.0 + 10.0 * i, 0.0);
  r.width = 7.0;
  r.edge_lines = true;
  r.seed = 5;
  return r;
}

/// A camera looking east along the road, `forward` metres down it, `lateral` to the left.
Eigen::Isometry3d camera_pose(double forward, double lateral, double yaw = 0.0, double right = 0.0) {
  Eigen::Matrix3d base_R_optical;
  base_R_optical << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * base_R_optical;
  T.translation() = Eigen::Vector3d(forward, lateral, kH) + T.linear() * Eigen::Vector3d(right, 0, 0);
  return T;
}

Primitive box(double x, double y, double hz, double yaw) {
  Primitive p;
  p.centre = Eigen::Vector3d(x, y, hz);
  p.set_yaw(yaw);
  p.half = Eigen::Vector3d(2.0, 1.0, hz);
  p.material = Material::kFacade;
  p.colour = Eigen::Vector3f(0.5f, 0.4f, 0.3f);
  return p;
}

Scene flat_scene(std::vector<Primitive> statics = {}) {
  return Scene(RoadNetwork({straight_road()}), Terrain(), std::move(statics), 3);
}

SensorModel quiet_sensor() {
  SensorModel s;
  s.noise_sigma = 0.0;
  s.vignetting = 0.0;
  return s;
}

}  // namespace

TEST(SimRoadNetwork, NearestGivesOffsetAndArcLength) {
  Road r;
  r.points = {{0, 0}, {10, 0}, {10, 10}};
  r.width = 6.0;
  RoadNetwork net({r});
  RoadHit h = net.nearest(5.0, 2.0);
  ASSERT_EQ(h.road, 0);
  EXPECT_NEAR(h.offset, 2.0, 1e-12);  // left of travel is positive
  EXPECT_NEAR(h.s, 5.0, 1e-12);
  h = net.nearest(12.0, 6.0);  // right of the second segment (travelling north)
  EXPECT_NEAR(h.offset, -2.0, 1e-12);
  EXPECT_NEAR(h.s, 16.0, 1e-12);
  EXPECT_TRUE(net.on_road(5.0, 2.9));
  EXPECT_FALSE(net.on_road(5.0, 3.1));
  EXPECT_EQ(net.nearest(100.0, 100.0).road, -1);
  EXPECT_THROW(RoadNetwork({Road{}}), std::invalid_argument);
}

namespace {

/// nearest() by a scan of every segment of every road, with nothing skipped.
RoadHit nearest_by_scan(const std::vector<Road>& roads, double reach, double x, double y) {
  RoadHit hit;
  double best_edge = 1e18, second_edge = 1e18;
  int second = -1;
  for (size_t r = 0; r < roads.size(); ++r) {
    double s0 = 0.0;
    const double half = 0.5 * roads[r].width;
    for (size_t i = 0; i + 1 < roads[r].points.size(); ++i) {
      const Eigen::Vector2d a = roads[r].points[i], ab = roads[r].points[i + 1] - a;
      const double len2 = ab.squaredNorm(), px = x - a.x(), py = y - a.y();
      const double dot = px * ab.x() + py * ab.y();
      const double t = len2 > 0.0 && dot > 0.0 ? (dot >= len2 ? 1.0 : dot / len2) : 0.0;
      const double ex = x - (a.x() + t * ab.x()), ey = y - (a.y() + t * ab.y());
      const double dist = std::sqrt(ex * ex + ey * ey), edge = dist - half;
      const int road = static_cast<int>(r);
      if (edge <= reach && edge < best_edge) {
        if (hit.road >= 0 && hit.road != road) second = hit.road, second_edge = best_edge;
        best_edge = edge;
        hit.road = road;
        hit.distance = dist;
        hit.offset = ab.x() * py - ab.y() * px >= 0.0 ? dist : -dist;
        hit.s = s0 + t * std::sqrt(len2);
      } else if (edge <= reach && road != hit.road && edge < second_edge) {
        second = road, second_edge = edge;
      }
      s0 += ab.norm();
    }
  }
  hit.second_road = second >= 0 && second_edge < 0.0 ? second : -1;
  return hit;
}

}  // namespace

TEST(SimRoadNetwork, IndexedQueryGivesWhatTheScanOfAllSegmentsGives) {
  // Curves of short segments (0.5-3 m), a wide road crossing them, a T junction and a
  // dead end: at 200000 points over and around them, the grid index (which lists in each
  // cell only the segments that can decide it) must give exactly the full scan's answer.
  std::vector<Road> roads(4);
  for (int i = 0; i <= 120; ++i) {
    const double a = 0.02 * i;
    roads[0].points.emplace_back(40.0 * std::cos(a), 40.0 * std::sin(a) + 0.7 * std::sin(3.1 * i));
  }
  roads[0].width = 6.0;
  roads[1].points = {{-60.0, 20.0}, {80.0, 20.0}};
  roads[1].width = 11.0;
  for (int i = 0; i <= 40; ++i) roads[2].points.emplace_back(10.0 + 0.5 * i * std::cos(0.01 * i * i), 20.0 - 1.5 * i);
  roads[2].width = 5.0;
  roads[3].points = {{-30.0, -30.0}, {-29.0, -29.5}, {-10.0, -25.0}};
  roads[3].width = 7.0;
  const RoadNetwork net(roads);
  int on_road = 0, seconds = 0, mismatches = 0;
  uint32_t h = 1;
  for (int i = 0; i < 200000; ++i) {
    h = hash_lattice(i, 0, 77u);
    const double x = -80.0 + 180.0 * (h & 0xFFFF) / 65535.0, y = -80.0 + 160.0 * (h >> 16) / 65535.0;
    const RoadHit a = net.nearest(x, y), b = nearest_by_scan(roads, 8.0, x, y);
    const bool same = a.road == b.road && a.second_road == b.second_road &&
                      (a.road < 0 || (a.offset == b.offset && a.s == b.s && a.distance == b.distance));
    mismatches += !same;
    on_road += a.road >= 0;
    seconds += a.second_road >= 0;
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(on_road, 50000);  // the points did test roads, reach and junctions
  EXPECT_GT(seconds, 500);
}

TEST(SimPrimitives, RayHitsBoxCylinderEllipsoidAtKnownDistance) {
  Primitive p = box(10.0, 0.0, 1.0, M_PI / 2);  // turned: 1 m half extent along x now
  double t;
  Eigen::Vector3d n;
  ASSERT_TRUE(intersect(p, {0, 0, 1}, {1, 0, 0}, 0.0, 1e9, &t, &n));
  EXPECT_NEAR(t, 9.0, 1e-9);
  EXPECT_NEAR(n.x(), -1.0, 1e-9);
  p.shape = Shape::kCylinder;
  p.half = Eigen::Vector3d(0.5, 0.5, 1.0);
  ASSERT_TRUE(intersect(p, {0, 0, 1}, {2, 0, 0}, 0.0, 1e9, &t, &n));
  EXPECT_NEAR(t, 4.75, 1e-9);  // direction of length 2: 9.5 m away
  p.shape = Shape::kEllipsoid;
  p.half = Eigen::Vector3d(3.0, 1.0, 1.0);
  ASSERT_TRUE(intersect(p, {10, 0, 10}, {0, 0, -1}, 0.0, 1e9, &t, &n));
  EXPECT_NEAR(t, 8.0, 1e-9);  // the top of the ellipsoid is at z = 1 + 1
  EXPECT_FALSE(intersect(p, {10, 5, 10}, {0, 0, -1}, 0.0, 1e9, &t, &n));
}

TEST(SimRender, FlatGroundDisparityIsFBOverZ) {
  const Scene scene = flat_scene();
  const CameraModel cam = small_camera();
  const ViewImages v = render_view(scene, {}, cam, camera_pose(0, -1.75), quiet_sensor(), RenderSettings());
  int checked = 0;
  for (int r = static_cast<int>(cam.cy) + 3; r < cam.height; ++r) {
    // Ground plane at height h below a level camera: Z = f h / (v - cy), disparity = B (v - cy) / h.
    const double z = kF * kH / (r - cam.cy);
    for (int c = 0; c < cam.width; ++c) {
      const float depth = v.depth.at<float>(r, c);
      ASSERT_NEAR(depth, z, 1e-4 * z) << "row " << r << " col " << c;
      EXPECT_NEAR(kF * kB / depth, kB * (r - cam.cy) / kH, 1e-5);
      ++checked;
    }
  }
  EXPECT_GT(checked, 20000);
  // Above the horizon there is no surface: depth 0 and the sky label.
  EXPECT_EQ(v.depth.at<float>(10, 100), 0.0f);
  EXPECT_EQ(v.label.at<uint8_t>(10, 100), kLabelSky);
  // The camera is 1.75 m right of the centre line of a 7 m road: at the bottom row
  // (3.6 m ahead, 2.25 m either side) the left corner is road and the right one is not.
  EXPECT_EQ(v.label.at<uint8_t>(cam.height - 1, 0), kLabelRoad);
  EXPECT_EQ(v.label.at<uint8_t>(cam.height - 1, cam.width - 1), kLabelOther);
}

/// Mean absolute difference on the road between the left image and the right image
/// sampled at u - (disparity + bias).
double warp_error(const ViewImages& left, const ViewImages& right, double bias) {
  cv::Mat gl, gr;
  cv::cvtColor(left.rgb, gl, cv::COLOR_RGB2GRAY);
  cv::cvtColor(right.rgb, gr, cv::COLOR_RGB2GRAY);
  cv::Mat mapx(gl.size(), CV_32F), mapy(gl.size(), CV_32F);
  for (int r = 0; r < gl.rows; ++r)
    for (int c = 0; c < gl.cols; ++c) {
      const float d = left.depth.at<float>(r, c);
      mapx.at<float>(r, c) = d > 0 ? static_cast<float>(c - kF * kB / d - bias) : -1.f;
      mapy.at<float>(r, c) = static_cast<float>(r);
    }
  cv::Mat warped;
  cv::remap(gr, warped, mapx, mapy, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  double sum = 0;
  int n = 0;
  for (int r = 0; r < gl.rows; ++r)
    for (int c = 0; c < gl.cols; ++c)
      if (left.label.at<uint8_t>(r, c) == kLabelRoad && mapx.at<float>(r, c) > 1) {
        sum += std::abs(gl.at<uint8_t>(r, c) - warped.at<uint8_t>(r, c));
        ++n;
      }
  return n > 1000 ? sum / n : 1e9;
}

TEST(SimRender, RightImageWarpsOntoLeftWithGroundTruthDisparity) {
  std::vector<Primitive> statics = {box(30.0, 6.0, 3.0, 0.3)};
  const Scene scene = flat_scene(statics);
  const CameraModel cam = small_camera();
  SensorModel sensor;  // with sensor noise, as the dataset has it
  const ViewImages left = render_view(scene, {}, cam, camera_pose(0, -1.75), sensor, RenderSettings());
  sensor.noise_seed = 1;
  const ViewImages right = render_view(scene, {}, cam, camera_pose(0, -1.75, 0.0, kB), sensor, RenderSettings());
  const double err = warp_error(left, right, 0.0);
  std::printf("[ sim      ] road warp error %.2f DN (1 px off: %.2f DN)\n", err, warp_error(left, right, 1.0));
  EXPECT_LT(err, 2.5);
  // The bound is meaningful: a disparity wrong by one pixel is clearly worse.
  EXPECT_GT(warp_error(left, right, 1.0), 1.5 * err);
}

TEST(SimRender, ConsecutiveFramesAgreeWithTheMotion) {
  std::vector<Primitive> statics = {box(25.0, 6.0, 3.0, 0.3), box(40.0, -7.0, 4.0, -0.2)};
  const Scene scene = flat_scene(statics);
  const CameraModel cam = small_camera();
  const Eigen::Isometry3d A = camera_pose(0, -1.75), B = camera_pose(1.5, -1.6, 0.03);
  const ViewImages a = render_view(scene, {}, cam, A, quiet_sensor(), RenderSettings());
  const ViewImages b = render_view(scene, {}, cam, B, quiet_sensor(), RenderSettings());
  const Eigen::Isometry3d b_T_a = B.inverse() * A;
  int agree = 0, total = 0;
  double photometric = 0;
  for (int r = 0; r < cam.height; r += 2)
    for (int c = 0; c < cam.width; c += 2) {
      const float z = a.depth.at<float>(r, c);
      if (z <= 0 || z > 40) continue;
      const Eigen::Vector3d p = b_T_a * Eigen::Vector3d((c - cam.cx) / cam.fx * z, (r - cam.cy) / cam.fy * z, z);
      const int u = static_cast<int>(std::lround(cam.fx * p.x() / p.z() + cam.cx));
      const int v = static_cast<int>(std::lround(cam.fy * p.y() / p.z() + cam.cy));
      if (p.z() <= 0 || u < 0 || v < 0 || u >= cam.width || v >= cam.height) continue;
      ++total;
      const float zb = b.depth.at<float>(v, u);
      // Compared as stereo disparity: rounding to the nearest pixel changes the ground's
      // disparity by at most B / (2 h) = 0.035 px, whatever the depth.
      if (zb > 0 && std::abs(kF * kB / zb - kF * kB / p.z()) < 0.1) ++agree;
      cv::Vec3b ca = a.rgb.at<cv::Vec3b>(r, c), cb = b.rgb.at<cv::Vec3b>(v, u);
      photometric += std::abs(ca[1] - cb[1]);
    }
  ASSERT_GT(total, 2500);
  std::printf("[ sim      ] reprojected depth agrees at %.1f %% of pixels, green error %.1f DN\n",
              100.0 * agree / total, photometric / total);
  EXPECT_GT(static_cast<double>(agree) / total, 0.98);
  EXPECT_LT(photometric / total, 12.0);
}

TEST(SimRender, SameSceneAndSeedGiveIdenticalImages) {
  std::vector<Primitive> statics = {box(25.0, 6.0, 3.0, 0.3)};
  const Scene scene = flat_scene(statics);
  SensorModel s;
  s.noise_seed = 42;
  const ViewImages a = render_view(scene, {}, small_camera(), camera_pose(0, -1.75), s, RenderSettings());
  const ViewImages b = render_view(scene, {}, small_camera(), camera_pose(0, -1.75), s, RenderSettings());
  EXPECT_EQ(cv::norm(a.rgb, b.rgb, cv::NORM_INF), 0.0);
  s.noise_seed = 43;
  const ViewImages c = render_view(scene, {}, small_camera(), camera_pose(0, -1.75), s, RenderSettings());
  EXPECT_GT(cv::norm(a.rgb, c.rgb, cv::NORM_L1), 0.0);
}

TEST(SimOrtho, RoadMaskMatchesTheRenderedRoadAndObjectsCoverIt) {
  Primitive car = box(20.0, 0.0, 0.7, 0.0);
  car.label = kLabelMoving;
  const Scene scene = flat_scene();
  // 80 m x 40 m at 0.25 m/px, lower-left corner at (0, -20): the road runs along row 80.
  const OrthoImages o = render_ortho(scene, {car}, 0.0, -20.0, 320, 160, 0.25, 2);
  int road = 0, both = 0, moving = 0;
  for (int r = 0; r < o.road.rows; ++r)
    for (int c = 0; c < o.road.cols; ++c) {
      const bool is_road = o.road.at<uint8_t>(r, c) != 0;
      const double y = -20.0 + (160 - r - 0.5) * 0.25;
      EXPECT_EQ(is_road, std::abs(y) < 3.5) << "row " << r;
      road += is_road;
      if (o.label.at<uint8_t>(r, c) == kLabelRoad) both += is_road;
      moving += o.label.at<uint8_t>(r, c) == kLabelMoving;
    }
  // The car (4 m x 2 m = 16 x 8 px) hides that much road and nothing else does.
  EXPECT_EQ(moving, 128);
  EXPECT_EQ(both, road - moving);
  // Asphalt is dark and grass is green in the rendered image.
  const cv::Scalar asphalt = cv::mean(o.rgb(cv::Rect(0, 72, 320, 16)));
  const cv::Scalar grass = cv::mean(o.rgb(cv::Rect(0, 0, 320, 40)));
  EXPECT_LT(asphalt[0] + asphalt[1] + asphalt[2], 0.5);
  EXPECT_GT(grass[1], 1.2 * grass[0]);
  EXPECT_GT(grass[1], 1.2 * grass[2]);
}

TEST(SimNoise, FootprintRemovesDetailAndKeepsTheMean) {
  double fine = 0, coarse = 0, mean = 0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    const double x = 0.013 * i, y = 0.007 * i;
    const float f = fbm(x, y, 0.2, 4, 0.001, 9), c = fbm(x, y, 0.2, 4, 1.0, 9);
    fine += f * f;
    coarse += c * c;
    mean += f;
  }
  EXPECT_GT(fine / n, 1e-3);   // detail is there when the pixel is small
  EXPECT_EQ(coarse, 0.0);      // and filtered away when it is larger than every octave
  EXPECT_LT(std::abs(mean / n), 0.05);
  EXPECT_FLOAT_EQ(band_coverage(0.0, -0.5, 0.5, 2.0), 0.5f);
  EXPECT_FLOAT_EQ(band_coverage(0.0, -0.5, 0.5, 0.5), 1.0f);
}

TEST(SimGround, LaneArrowBeforeTheStopLineOfTheArrivingLane) {
  Road r;
  r.points = {{0, 0}, {100, 0}};
  r.width = 7.0;
  r.side = RoadSide::kCurb;
  r.sidewalk_m = 2.0;
  r.centre_line = false;
  r.crosswalk_end = true;
  r.clear_end = 5.0;   // the crosswalk starts 5 m before the last point (s = 95)
  r.paint_wear = -1.f;  // no worn paint
  r.seed = 3;
  const RoadNetwork net({r});
  auto bright = [&](double s, double offset) { return ground_albedo(net, s, offset, 0.005, 1).albedo.x() > 0.4f; };
  // Traffic arriving at the last point drives in +x on the right half (offset < 0), lane
  // centre -1.75. Stop line 4.6-5.0 m before the crosswalk (s = 90.0-90.4); the arrow's
  // head from 5.8 to 7.0 m (s = 88.0-89.2, 0.9 m wide at its base), the shaft to 10 m.
  EXPECT_TRUE(bright(90.2, -1.0));    // stop line
  EXPECT_FALSE(bright(90.2, 1.0));    // no stop line for the departing lane
  EXPECT_TRUE(bright(86.5, -1.75));   // shaft
  EXPECT_FALSE(bright(86.5, -1.55));  // beside the 0.16 m shaft
  EXPECT_FALSE(bright(86.5, 1.75));   // no arrow in the departing lane
  EXPECT_TRUE(bright(88.3, -1.45));   // head, 0.9 m behind its tip: 0.34 m half width
  EXPECT_FALSE(bright(88.3, -1.33));
  EXPECT_FALSE(bright(88.9, -1.55));  // the head narrows towards the tip (0.11 m here)
  EXPECT_FALSE(bright(80.0, -1.75));  // nothing before the tail
  EXPECT_FALSE(bright(89.5, -1.75));  // nor between the tip and the stop line
}

TEST(SimGround, BatchGivesTheAlbedoOfEachPoint) {
  // A rural road (asphalt, gravel shoulder, grass) crossing a village street (curb,
  // sidewalk), points across every zone, the junction and open grass, and footprints from
  // none (0) to coarser than every texture: the batch (vectorized loops) must give
  // exactly the point-by-point albedo and label.
  Road rural = straight_road();
  rural.edge_lines = false;
  Road street;
  street.points = {{20.0, -60.0}, {20.0, 60.0}};
  street.width = 6.0;
  street.side = RoadSide::kCurb;
  street.sidewalk_m = 2.0;
  street.crosswalk_end = true;
  street.seed = 9;
  const RoadNetwork net({rural, street});
  std::vector<double> x, y, fp;
  for (int i = 0; i < 4000; ++i) {
    x.push_back(-30.0 + 0.0173 * i);
    y.push_back(-14.0 + 0.0071 * i);  // from 14 m right of the rural road to 14 m left of it
    fp.push_back(std::vector<double>{0.0, 0.004, 0.011, 0.03, 0.09, 0.4, 3.0}[i % 7]);
  }
  for (int i = 0; i < 3000; ++i) {  // along and across the street, through the junction
    x.push_back(8.0 + 0.008 * i);
    y.push_back(-10.0 + 0.0067 * i);
    fp.push_back(0.002 + 0.0001 * (i % 50));
  }
  const int n = static_cast<int>(x.size());
  std::vector<SurfaceSample> batch(n);
  ground_albedo_batch(net, n, x.data(), y.data(), fp.data(), 7u, batch.data());
  int road = 0, kerb_or_grass = 0, mismatches = 0;
  for (int i = 0; i < n; ++i) {
    const SurfaceSample one = ground_albedo(net, x[i], y[i], fp[i], 7u);
    if (one.albedo != batch[i].albedo || one.label != batch[i].label) ++mismatches;
    road += one.label == kLabelRoad;
    kerb_or_grass += one.label == kLabelOther;
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(road, 1000);  // the points did cover both kinds of ground
  EXPECT_GT(kerb_or_grass, 1000);
}

TEST(SimRender, StereoPairIsTheTwoSingleViews) {
  // Hills (Newton's method along each row), a box that both cameras see, the sky that the
  // pair computes once: render_stereo() must give exactly what two render_view() give.
  const Scene scene(RoadNetwork({straight_road()}), Terrain(3.0, 200.0, 4), {box(25.0, 6.0, 3.0, 0.3)}, 3);
  SensorModel left, right;
  left.noise_seed = 11;
  right.noise_seed = 12;
  right.gain = 1.01;
  const CameraModel cam = small_camera();
  const Eigen::Isometry3d L = camera_pose(0, -1.75), R = camera_pose(0, -1.75, 0.0, kB);
  for (int ss : {1, 2}) {
    RenderSettings settings;
    settings.supersample = ss;
    const std::array<ViewImages, 2> pair = render_stereo(scene, {}, cam, L, R, left, right, settings);
    const ViewImages a = render_view(scene, {}, cam, L, left, settings);
    const ViewImages b = render_view(scene, {}, cam, R, right, settings);
    EXPECT_EQ(cv::norm(pair[0].rgb, a.rgb, cv::NORM_INF), 0.0) << ss;
    EXPECT_EQ(cv::norm(pair[1].rgb, b.rgb, cv::NORM_INF), 0.0) << ss;
    EXPECT_EQ(cv::norm(pair[0].depth, a.depth, cv::NORM_INF), 0.0) << ss;
    EXPECT_EQ(cv::norm(pair[1].label, b.label, cv::NORM_INF), 0.0) << ss;
    EXPECT_GT(cv::norm(pair[0].rgb, pair[1].rgb, cv::NORM_L1), 0.0) << ss;  // two different views
  }
}
