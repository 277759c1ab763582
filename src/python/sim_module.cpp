// satloc._sim: the simulator's C++ renderer (satloc::sim) for the Python front end.
// The Python side builds the world (roads, scenery, traffic, route) and writes the
// dataset; this module only ray-casts. Rendering releases the GIL.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cstring>
#include <cmath>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include <opencv2/core/utility.hpp>

#include "satloc/geo/local_frame.h"
#include "satloc/sim/motion_blur.h"
#include "satloc/sim/renderer.h"

namespace py = pybind11;
using namespace satloc::sim;

namespace {

using F64 = py::array_t<double, py::array::c_style | py::array::forcecast>;

template <typename T>
T get(const py::dict& d, const char* key, T fallback) {
  return d.contains(key) ? d[key].cast<T>() : fallback;
}

Road road_from_dict(const py::dict& d, size_t index) {
  Road road;
  F64 pts = d["points"].cast<F64>();
  if (pts.ndim() != 2 || pts.shape(1) != 2)
    throw std::invalid_argument("road " + std::to_string(index) + ": points must be an N x 2 array");
  for (py::ssize_t i = 0; i < pts.shape(0); ++i) road.points.emplace_back(pts.at(i, 0), pts.at(i, 1));
  road.width = get<double>(d, "width", 7.0);
  road.lanes = get<int>(d, "lanes", 2);
  road.side = static_cast<RoadSide>(get<int>(d, "side", 0));
  road.sidewalk_m = get<double>(d, "sidewalk_m", 0.0);
  road.shoulder_m = get<double>(d, "shoulder_m", 1.0);
  road.centre_line = get<bool>(d, "centre_line", true);
  road.centre_dashed = get<bool>(d, "centre_dashed", true);
  road.edge_lines = get<bool>(d, "edge_lines", false);
  road.crosswalk_start = get<bool>(d, "crosswalk_start", false);
  road.crosswalk_end = get<bool>(d, "crosswalk_end", false);
  road.clear_start = get<double>(d, "clear_start", 0.0);
  road.clear_end = get<double>(d, "clear_end", 0.0);
  road.paint_wear = get<float>(d, "paint_wear", 0.3f);
  road.seed = get<uint32_t>(d, "seed", static_cast<uint32_t>(index));
  // The other capture's changes (satloc.sim.capture): rows (s0, s1, dash_shift, removed)
  // and (s0, s1, lo, hi, tone).
  auto rows = [&](const char* key, py::ssize_t columns) {
    F64 a = d.contains(key) ? d[key].cast<F64>() : F64(std::vector<py::ssize_t>{0, columns});
    if (a.size() > 0 && (a.ndim() != 2 || a.shape(1) != columns))
      throw std::invalid_argument("road " + std::to_string(index) + ": " + key + " must be an N x " +
                                  std::to_string(columns) + " array");
    return a;
  };
  const F64 paint = rows("paint_changes", 4), patches = rows("resurfaced", 5);
  for (py::ssize_t i = 0; i < (paint.size() ? paint.shape(0) : 0); ++i)
    road.paint_changes.push_back({paint.at(i, 0), paint.at(i, 1), paint.at(i, 2), paint.at(i, 3) != 0.0});
  for (py::ssize_t i = 0; i < (patches.size() ? patches.shape(0) : 0); ++i)
    road.resurfaced.push_back({patches.at(i, 0), patches.at(i, 1), patches.at(i, 2), patches.at(i, 3),
                               static_cast<float>(patches.at(i, 4))});
  return road;
}

std::vector<Primitive> primitives_from(const F64& a, const char* what) {
  if (a.size() == 0) return {};
  if (a.ndim() != 2 || a.shape(1) != kPrimitiveColumns)
    throw std::invalid_argument(std::string(what) + ": expected an N x " + std::to_string(kPrimitiveColumns) +
                                " array");
  return primitives_from_rows(a.data(), static_cast<int>(a.shape(0)));
}

py::array_t<uint8_t> to_numpy_u8(const cv::Mat& m) {
  std::vector<py::ssize_t> shape{m.rows, m.cols};
  if (m.channels() > 1) shape.push_back(m.channels());
  py::array_t<uint8_t> a(shape);
  std::memcpy(a.mutable_data(), m.data, m.total() * m.elemSize());
  return a;
}

py::array_t<float> to_numpy_f32(const cv::Mat& m) {
  std::vector<py::ssize_t> shape{m.rows, m.cols};
  if (m.channels() > 1) shape.push_back(m.channels());
  py::array_t<float> a(shape);
  std::memcpy(a.mutable_data(), m.data, m.total() * m.elemSize());
  return a;
}

std::unique_ptr<Scene> make_scene(const py::list& roads, double hill_amplitude, double hill_wavelength,
                                  const F64& statics, uint32_t seed, double sun_azimuth, double sun_elevation,
                                  double ambient, bool shadows) {
  std::vector<Road> rs;
  for (size_t i = 0; i < roads.size(); ++i) rs.push_back(road_from_dict(roads[i].cast<py::dict>(), i));
  Lighting light;
  light.sun_azimuth_rad = sun_azimuth;
  light.sun_elevation_rad = sun_elevation;
  light.ambient = ambient;
  light.shadows = shadows;
  std::vector<Primitive> solids = primitives_from(statics, "statics");
  py::gil_scoped_release release;  // the shadow casters of a large world take a moment
  return std::make_unique<Scene>(RoadNetwork(std::move(rs)), Terrain(hill_amplitude, hill_wavelength, seed + 101u),
                                 std::move(solids), seed, light);
}

CameraModel camera_from(const py::dict& camera) {
  CameraModel cam;
  cam.width = camera["width"].cast<int>();
  cam.height = camera["height"].cast<int>();
  cam.fx = camera["fx"].cast<double>();
  cam.fy = camera["fy"].cast<double>();
  cam.cx = camera["cx"].cast<double>();
  cam.cy = camera["cy"].cast<double>();
  if (cam.width <= 0 || cam.height <= 0) throw std::invalid_argument("camera: width and height must be positive");
  return cam;
}

Eigen::Isometry3d pose_from(const F64& pose, const char* what) {
  if (pose.ndim() != 2 || pose.shape(0) != 4 || pose.shape(1) != 4)
    throw std::invalid_argument(std::string(what) + ": expected a 4 x 4 map_T_optical matrix");
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = pose.at(r, c);
  return Eigen::Isometry3d(m);
}

py::tuple view_tuple(const ViewImages& v) {
  return py::make_tuple(to_numpy_u8(v.rgb), to_numpy_f32(v.depth), to_numpy_u8(v.label));
}

py::tuple render(const Scene& scene, const F64& dynamic, const py::dict& camera, const F64& pose, double gain,
                 double noise_sigma, double vignetting, uint32_t noise_seed, int supersample) {
  const CameraModel cam = camera_from(camera);
  const Eigen::Isometry3d T = pose_from(pose, "pose");
  SensorModel sensor{gain, noise_sigma, vignetting, noise_seed};
  RenderSettings settings;
  settings.supersample = supersample;
  const std::vector<Primitive> dyn = primitives_from(dynamic, "dynamic");
  ViewImages v;
  {
    py::gil_scoped_release release;
    v = render_view(scene, dyn, cam, T, sensor, settings);
  }
  return view_tuple(v);
}

/// An H x W (x C) numpy array and a cv::Mat header over its memory: the renderer writes
/// straight into the array that Python receives (no copy of the images after rendering).
template <typename T>
py::array_t<T> numpy_image(int rows, int cols, int channels, int cv_type, cv::Mat* view) {
  std::vector<py::ssize_t> shape{rows, cols};
  if (channels > 1) shape.push_back(channels);
  py::array_t<T> a(shape);
  *view = cv::Mat(rows, cols, cv_type, a.mutable_data());
  return a;
}

/// Both cameras of a stereo pair: ((rgb, depth, label) of the left, the same of the right).
py::tuple render_pair(const Scene& scene, const F64& dynamic, const py::dict& camera, const F64& left_pose,
                      const F64& right_pose, double left_gain, double right_gain, double noise_sigma,
                      double vignetting, uint32_t left_seed, uint32_t right_seed, int supersample) {
  const CameraModel cam = camera_from(camera);
  const Eigen::Isometry3d L = pose_from(left_pose, "left_pose"), R = pose_from(right_pose, "right_pose");
  const SensorModel ls{left_gain, noise_sigma, vignetting, left_seed}, rs{right_gain, noise_sigma, vignetting, right_seed};
  RenderSettings settings;
  settings.supersample = supersample;
  const std::vector<Primitive> dyn = primitives_from(dynamic, "dynamic");
  std::array<ViewImages, 2> v;
  py::tuple views(2);
  for (size_t i = 0; i < 2; ++i)
    views[i] = py::make_tuple(numpy_image<uint8_t>(cam.height, cam.width, 3, CV_8UC3, &v[i].rgb),
                              numpy_image<float>(cam.height, cam.width, 1, CV_32F, &v[i].depth),
                              numpy_image<uint8_t>(cam.height, cam.width, 1, CV_8U, &v[i].label));
  {
    py::gil_scoped_release release;
    render_stereo(scene, dyn, cam, L, R, ls, rs, settings, &v);
  }
  return views;
}

/// The ortho render; `sun_azimuth`, `sun_elevation` (radians, both or neither): the sun
/// of this capture instead of the scene's.
py::tuple ortho(const Scene& scene, const F64& extra, double x0, double y0, int width, int height,
                double resolution, int supersample, std::optional<double> sun_azimuth,
                std::optional<double> sun_elevation) {
  if (width <= 0 || height <= 0 || !(resolution > 0.0))
    throw std::invalid_argument("render_ortho: size and resolution must be positive");
  if (sun_azimuth.has_value() != sun_elevation.has_value())
    throw std::invalid_argument("render_ortho: give both sun_azimuth and sun_elevation, or neither");
  Lighting light = scene.lighting();
  if (sun_elevation) {
    if (!(*sun_elevation > 0.0 && *sun_elevation <= M_PI / 2 + 1e-12))
      throw std::invalid_argument("render_ortho: sun_elevation must be in (0, pi/2] radians");
    light.sun_azimuth_rad = *sun_azimuth;
    light.sun_elevation_rad = *sun_elevation;
  }
  const std::vector<Primitive> ex = primitives_from(extra, "extra");
  OrthoImages o;
  {
    py::gil_scoped_release release;
    o = render_ortho(scene, ex, x0, y0, width, height, resolution, supersample, &light);
  }
  return py::make_tuple(to_numpy_f32(o.rgb), to_numpy_u8(o.road), to_numpy_u8(o.label));
}

void set_albedo_map(Scene& scene, const py::array_t<float, py::array::c_style | py::array::forcecast>& rgb,
                    const py::array_t<uint8_t, py::array::c_style | py::array::forcecast>& valid, double x0,
                    double y0, double resolution) {
  if (rgb.ndim() != 3 || rgb.shape(2) != 3 || valid.ndim() != 2 || valid.shape(0) != rgb.shape(0) ||
      valid.shape(1) != rgb.shape(1))
    throw std::invalid_argument("set_albedo_map: expected an H x W x 3 float image and an H x W mask");
  if (!(resolution > 0.0)) throw std::invalid_argument("set_albedo_map: resolution must be positive");
  const int h = static_cast<int>(rgb.shape(0)), w = static_cast<int>(rgb.shape(1));
  cv::Mat m(h, w, CV_32FC3, const_cast<float*>(rgb.data()));
  cv::Mat v(h, w, CV_8U, const_cast<uint8_t*>(valid.data()));
  scene.set_albedo_map(m, v, x0, y0, resolution);
}

/// Nearest-road query for N points: (road index or -1, signed offset, arc length, distance).
/// The points are independent, so both cores share them (the satellite's road mask asks
/// for every pixel of the map).
py::tuple road_query(const Scene& scene, const F64& xy) {
  if (xy.ndim() != 2 || xy.shape(1) != 2) throw std::invalid_argument("road_query: expected an N x 2 array");
  const py::ssize_t n = xy.shape(0);
  py::array_t<int> road(n);
  py::array_t<double> offset(n), s(n), dist(n);
  const double* p = xy.data();
  int* r = road.mutable_data();
  double *o = offset.mutable_data(), *a = s.mutable_data(), *d = dist.mutable_data();
  {
    py::gil_scoped_release release;
    constexpr py::ssize_t kChunk = 1 << 14;
    cv::parallel_for_(cv::Range(0, static_cast<int>((n + kChunk - 1) / kChunk)), [&](const cv::Range& range) {
      for (py::ssize_t i = range.start * kChunk; i < std::min(n, range.end * kChunk); ++i) {
        const RoadHit h = scene.roads().nearest(p[2 * i], p[2 * i + 1]);
        r[i] = h.road;
        o[i] = h.offset;
        a[i] = h.s;
        d[i] = h.road >= 0 ? h.distance : 1e9;
      }
    });
  }
  return py::make_tuple(road, offset, s, dist);
}

py::tuple terrain(const Scene& scene, const F64& xy) {
  if (xy.ndim() != 2 || xy.shape(1) != 2) throw std::invalid_argument("terrain: expected an N x 2 array");
  const py::ssize_t n = xy.shape(0);
  py::array_t<double> z(n), gx(n), gy(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    z.mutable_at(i) = scene.terrain().height(xy.at(i, 0), xy.at(i, 1));
    const Eigen::Vector2d g = scene.terrain().gradient(xy.at(i, 0), xy.at(i, 1));
    gx.mutable_at(i) = g.x();
    gy.mutable_at(i) = g.y();
  }
  return py::make_tuple(z, gx, gy);
}

/// An image blurred by the camera's motion over the exposure (satloc::sim::motion_blur).
py::array_t<uint8_t> blur(const py::array_t<uint8_t, py::array::c_style | py::array::forcecast>& image,
                          const py::array_t<float, py::array::c_style | py::array::forcecast>& depth,
                          const py::dict& camera, const F64& rotation, const F64& translation, int max_samples) {
  if (image.ndim() < 2 || depth.ndim() != 2 || depth.shape(0) != image.shape(0) || depth.shape(1) != image.shape(1))
    throw std::invalid_argument("motion_blur: expected an H x W (x 3) image and an H x W depth");
  if (rotation.size() != 3 || translation.size() != 3)
    throw std::invalid_argument("motion_blur: rotation and translation must have 3 elements");
  const int h = static_cast<int>(image.shape(0)), w = static_cast<int>(image.shape(1));
  const int channels = image.ndim() == 3 ? static_cast<int>(image.shape(2)) : 1;
  const CameraModel cam = camera_from(camera);
  ExposureMotion motion;
  for (int i = 0; i < 3; ++i) motion.rotation[i] = rotation.data()[i], motion.translation[i] = translation.data()[i];
  const cv::Mat in(h, w, CV_8UC(channels), const_cast<uint8_t*>(image.data()));
  const cv::Mat z(h, w, CV_32F, const_cast<float*>(depth.data()));
  cv::Mat out;
  {
    py::gil_scoped_release release;
    out = motion_blur(in, z, cam, motion, max_samples);
  }
  return to_numpy_u8(out);
}

/// WGS84 <-> map (GeographicLib's LocalCartesian, the project's map frame).
py::tuple geo_to_map(double lat0, double lon0, double alt0, const F64& lat, const F64& lon) {
  satloc::geo::LocalFrame frame({lat0, lon0, alt0});
  const py::ssize_t n = lat.size();
  py::array_t<double> x(n), y(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = frame.toMap({lat.data()[i], lon.data()[i], 0.0});
    x.mutable_at(i) = p.x();
    y.mutable_at(i) = p.y();
  }
  return py::make_tuple(x, y);
}

py::tuple map_to_geo(double lat0, double lon0, double alt0, const F64& x, const F64& y, const F64& z) {
  satloc::geo::LocalFrame frame({lat0, lon0, alt0});
  const py::ssize_t n = x.size();
  py::array_t<double> lat(n), lon(n), alt(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    const satloc::geo::GeoPoint g = frame.toGeo({x.data()[i], y.data()[i], z.data()[i]});
    lat.mutable_at(i) = g.lat;
    lon.mutable_at(i) = g.lon;
    alt.mutable_at(i) = g.alt;
  }
  return py::make_tuple(lat, lon, alt);
}

}  // namespace

PYBIND11_MODULE(_sim, m) {
  m.doc() = "satloc simulator renderer (C++ core module satloc::sim)";
  m.attr("PRIMITIVE_COLUMNS") = kPrimitiveColumns;
  py::class_<Scene>(m, "Scene")
      .def(py::init(&make_scene), py::arg("roads"), py::arg("hill_amplitude"), py::arg("hill_wavelength"),
           py::arg("statics"), py::arg("seed"), py::arg("sun_azimuth") = 0.8, py::arg("sun_elevation") = 0.9,
           py::arg("ambient") = 0.42, py::arg("shadows") = true)
      .def("render", &render, py::arg("dynamic"), py::arg("camera"), py::arg("map_T_optical"),
           py::arg("gain") = 1.0, py::arg("noise_sigma") = 1.2, py::arg("vignetting") = 0.25,
           py::arg("noise_seed") = 0, py::arg("supersample") = 1)
      .def("render_pair", &render_pair, py::arg("dynamic"), py::arg("camera"), py::arg("left_pose"),
           py::arg("right_pose"), py::arg("left_gain"), py::arg("right_gain"), py::arg("noise_sigma"),
           py::arg("vignetting"), py::arg("left_seed"), py::arg("right_seed"), py::arg("supersample") = 1)
      .def("render_ortho", &ortho, py::arg("extra"), py::arg("x0"), py::arg("y0"), py::arg("width"),
           py::arg("height"), py::arg("resolution"), py::arg("supersample") = 2, py::arg("sun_azimuth") = py::none(),
           py::arg("sun_elevation") = py::none())
      .def("set_albedo_map", &set_albedo_map, py::arg("linear_rgb"), py::arg("valid"), py::arg("x0"),
           py::arg("y0"), py::arg("resolution"))
      .def_property_readonly("lighting", [](const Scene& s) {
            const Lighting& l = s.lighting();
            py::dict d;
            d["sun_azimuth"] = l.sun_azimuth_rad, d["sun_elevation"] = l.sun_elevation_rad;
            d["ambient"] = l.ambient, d["shadows"] = l.shadows;
            return d;
          }, "the Scene arguments of its light: sun_azimuth, sun_elevation (radians), ambient, shadows")
      .def("road_query", &road_query)
      .def("terrain", &terrain);
  m.def("motion_blur", &blur, py::arg("image"), py::arg("depth"), py::arg("camera"), py::arg("rotation"),
        py::arg("translation"), py::arg("max_samples") = 9);
  m.def("geo_to_map", &geo_to_map);
  m.def("map_to_geo", &map_to_geo);
}
