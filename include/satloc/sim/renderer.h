#pragma once
/// @file
/// Ray-cast rendering of a simulated world: perspective views for the stereo cameras
/// (colour with sensor effects, exact depth, labels) and orthographic top views for the
/// satellite image and the road mask.

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "satloc/sim/ground.h"
#include "satloc/sim/primitives.h"
#include "satloc/sim/road_network.h"
#include "satloc/sim/shadows.h"

namespace satloc::sim {

/// Pinhole intrinsics of a rectified camera (pixels).
struct CameraModel {
  int width = 1024;
  int height = 768;
  double fx = 817.0, fy = 817.0, cx = 511.5, cy = 383.5;
};

/// Sensor effects applied after shading.
struct SensorModel {
  double gain = 1.0;          ///< exposure: multiplies the irradiance
  double noise_sigma = 1.2;   ///< read noise, standard deviation in 8-bit digital numbers
  double vignetting = 0.25;   ///< brightness loss at the image corners (0 = none)
  uint32_t noise_seed = 0;    ///< varies the noise per frame and camera
};

/// Quality settings.
struct RenderSettings {
  int supersample = 1;       ///< samples per pixel side (1 = one sample with analytic pre-filtering)
  double max_range = 800.0;  ///< rays beyond it see the sky
  double haze_m = 1200.0;    ///< distance at which haze reaches 63 %
};

/// The static world: roads, terrain, scenery and the light.
class Scene {
 public:
  Scene(RoadNetwork roads, Terrain terrain, std::vector<Primitive> statics, uint32_t seed,
        double sun_azimuth_rad = 0.8, double sun_elevation_rad = 0.9);
  Scene(RoadNetwork roads, Terrain terrain, std::vector<Primitive> statics, uint32_t seed, const Lighting& lighting);
  // The shadow casters point into statics_: a move keeps its buffer, a copy would not.
  Scene(const Scene&) = delete;
  Scene& operator=(const Scene&) = delete;
  Scene(Scene&&) = default;

  const RoadNetwork& roads() const { return roads_; }
  const Terrain& terrain() const { return terrain_; }
  const std::vector<Primitive>& statics() const { return statics_; }
  uint32_t seed() const { return seed_; }
  const Eigen::Vector3d& sun() const { return sun_; }
  const Lighting& lighting() const { return lighting_; }
  /// The static solids' shadow casters (none when lighting().shadows is false).
  const ShadowCasters* shadow_casters() const { return lighting_.shadows ? &casters_ : nullptr; }

  /// Ground albedo and label at (x, y), see ground_albedo(); inside an albedo map, the
  /// map's colour with procedural fine detail.
  SurfaceSample ground(double x, double y, double footprint) const;
  /// ground() of `n` points at once (the renderer's hot path, see ground_albedo_batch()).
  void ground_batch(int n, const double* x, const double* y, const double* footprint, SurfaceSample* out) const;

  /// Drapes an orthophoto as the ground albedo: `linear_rgb` CV_32FC3 (linear RGB, row 0
  /// north), `valid` CV_8U (0 = no data: the procedural ground shows), lower-left corner
  /// at map (x0, y0), `resolution` metres per pixel.
  void set_albedo_map(const cv::Mat& linear_rgb, const cv::Mat& valid, double x0, double y0, double resolution);

  /// Lit colour of a surface of `albedo` and unit normal `n` (shade_surface() with this
  /// scene's light); `lit` 0 in shadow (sky light only).
  /// (Inline: the renderer calls it for every sample.)
  Eigen::Vector3f shade(const Eigen::Vector3f& albedo, const Eigen::Vector3d& n, float lit = 1.0f) const {
    return shade_surface(albedo, n, sun_, lighting_.ambient, lit);
  }

  /// Indices of static primitives whose horizontal footprint may touch the square of
  /// half side `r` around (x, y).
  void statics_near(double x, double y, double r, std::vector<int>* out) const;

 private:
  /// Replaces the procedural albedo of `s` by the orthophoto's where it has data.
  void drape(double x, double y, double footprint, SurfaceSample* s) const;

  RoadNetwork roads_;
  Terrain terrain_;
  std::vector<Primitive> statics_;
  uint32_t seed_;
  Lighting lighting_;
  Eigen::Vector3d sun_;
  ShadowCasters casters_;
  double cell_ = 16.0;
  Eigen::Vector2d min_{0, 0};
  int nx_ = 0, ny_ = 0;
  std::vector<std::vector<int>> grid_;
  cv::Mat albedo_map_, albedo_valid_;
  double map_x0_ = 0, map_y0_ = 0, map_res_ = 1;
};

/// One rendered camera view.
struct ViewImages {
  cv::Mat rgb;    ///< CV_8UC3, RGB order
  cv::Mat depth;  ///< CV_32F, depth along the optical axis (metres), 0 where no surface
  cv::Mat label;  ///< CV_8U, satloc::sim::Label
};

/// Renders the view of a camera whose optical frame (z forward, x right, y down) has pose
/// `map_T_optical` in the map frame. `dynamic` holds the moving objects of this instant.
ViewImages render_view(const Scene& scene, const std::vector<Primitive>& dynamic, const CameraModel& camera,
                       const Eigen::Isometry3d& map_T_optical, const SensorModel& sensor,
                       const RenderSettings& settings);

/// Renders the two cameras of a stereo pair at one instant (what two render_view() calls
/// give, in one parallel loop; the sky colours are computed once for both when the two
/// cameras have the same orientation).
std::array<ViewImages, 2> render_stereo(const Scene& scene, const std::vector<Primitive>& dynamic,
                                        const CameraModel& camera, const Eigen::Isometry3d& map_T_left,
                                        const Eigen::Isometry3d& map_T_right, const SensorModel& left_sensor,
                                        const SensorModel& right_sensor, const RenderSettings& settings);

/// render_stereo() into `out`: images that already have the camera's size and type are
/// drawn into in place (no allocation, e.g. buffers reused across frames, or memory that
/// the caller owns); the others are allocated.
void render_stereo(const Scene& scene, const std::vector<Primitive>& dynamic, const CameraModel& camera,
                   const Eigen::Isometry3d& map_T_left, const Eigen::Isometry3d& map_T_right,
                   const SensorModel& left_sensor, const SensorModel& right_sensor, const RenderSettings& settings,
                   std::array<ViewImages, 2>* out);

/// An orthographic top view.
struct OrthoImages {
  cv::Mat rgb;   ///< CV_32FC3, linear RGB (the caller applies the satellite capture effects)
  cv::Mat road;  ///< CV_8U, 1 where the pixel centre is on asphalt (ignoring what covers it)
  cv::Mat label; ///< CV_8U, satloc::sim::Label of the visible surface at the pixel centre
};

/// Renders `width` x `height` pixels of `resolution` metres whose lower-left corner is at
/// map (x0, y0); row 0 is the north edge. `extra` adds objects (the cars of that capture).
/// Each pixel averages supersample^2 samples (area averaging of a real sensor).
/// `lighting`, when given, replaces the scene's light (a capture at another time of day).
OrthoImages render_ortho(const Scene& scene, const std::vector<Primitive>& extra, double x0, double y0, int width,
                         int height, double resolution, int supersample, const Lighting* lighting = nullptr);

}  // namespace satloc::sim
