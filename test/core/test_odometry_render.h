// Test helper: ray-cast renderer of textured planes seen by a rectified stereo rig, so
// that the odometry tests know the exact motion behind every pair of images. Written here
// (not with OpenGL) because the tests must run headless and bit-exact on any machine.
#pragma once

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "satloc/odometry/motion.h"

namespace satloc_test {

/** A textured plane n.X = d (world frame); texture coordinates along axis_u, axis_v. */
struct TexturedPlane {
  Eigen::Vector3d normal;
  double offset;
  Eigen::Vector3d origin;
  Eigen::Vector3d axis_u;
  Eigen::Vector3d axis_v;
  int texture = 0;  ///< Index into Scene::textures.
};

/** Planes plus their textures (grey, CV_32F, square) and the metres per texel. */
struct Scene {
  std::vector<TexturedPlane> planes;
  std::vector<cv::Mat> textures;
  double texel_m = 0.02;
  double max_range_m = 60.0;  // beyond: uniform fog, so that aliasing cannot make features
};

/** A random texture of sharp blocks at two scales and smooth blotches (seeded). */
inline cv::Mat random_texture(int size, unsigned seed) {
  cv::RNG rng(seed);
  cv::Mat out(size, size, CV_32F, cv::Scalar(0));
  for (int block : {6, 17, 64}) {
    cv::Mat small(size / block + 1, size / block + 1, CV_32F);
    rng.fill(small, cv::RNG::UNIFORM, 0.0, 1.0);
    cv::Mat big;
    cv::resize(small, big, cv::Size(), block, block, block > 32 ? cv::INTER_LINEAR : cv::INTER_NEAREST);
    out += big(cv::Rect(0, 0, size, size)) * (block > 32 ? 60.0 : 80.0);
  }
  return out;  // grey levels about 0..220
}

/** A road corridor: ground 1.7 m below the camera, walls at x = -6 and +7 m, a far wall. */
inline Scene corridor_scene(unsigned seed = 7) {
  Scene s;
  s.textures = {random_texture(2048, seed)};
  const Eigen::Vector3d X = Eigen::Vector3d::UnitX(), Y = Eigen::Vector3d::UnitY(), Z = Eigen::Vector3d::UnitZ();
  s.planes.push_back({Y, 1.7, {0, 1.7, 0}, X, Z});     // ground (y down)
  s.planes.push_back({X, -6.0, {-6, 0, 0}, Z, Y});     // left wall
  s.planes.push_back({X, 7.0, {7, 0, 0}, Z, Y});       // right wall
  s.planes.push_back({Z, 90.0, {0, 0, 90}, X, Y});     // far wall
  return s;
}

/**
 * A facade: a light wall with a grid of identical dark windows every period texels, and a
 * faint seeded grain, so that a window corner looks like its neighbours but for the grain
 * (a periodic texture, as the buildings of the simulator's urban world).
 */
inline cv::Mat facade_texture(int size, int period, unsigned seed) {
  cv::RNG rng(seed);
  cv::Mat out(size, size, CV_32F);
  rng.fill(out, cv::RNG::UNIFORM, 0.0, 12.0);
  out += 150.0;
  for (int v = period / 4; v + period / 2 <= size; v += period)
    for (int u = period / 4; u + period / 2 <= size; u += period)
    {
      cv::Mat window = out(cv::Rect(u, v, period / 2, period / 2));
      window -= 90.0;
    }
  return out;
}

/**
 * A street ending at a facade: the ground of corridor_scene and, 25 m ahead, a wall of
 * windows every 1.28 m (about 45 px at 23 m with f = 817 px).
 */
inline Scene facade_scene(unsigned seed = 7) {
  Scene s;
  s.textures = {random_texture(2048, seed), facade_texture(2048, 64, seed + 1)};
  const Eigen::Vector3d X = Eigen::Vector3d::UnitX(), Y = Eigen::Vector3d::UnitY(), Z = Eigen::Vector3d::UnitZ();
  s.planes.push_back({Y, 1.7, {0, 1.7, 0}, X, Z, 0});       // ground (y down)
  s.planes.push_back({Z, 25.0, {0, 0, 25}, X, Y, 1});       // facade
  return s;
}

inline float sample(const cv::Mat& tex, double tu, double tv) {
  const int n = tex.cols;
  tu -= std::floor(tu / n) * n;
  tv -= std::floor(tv / n) * n;
  const int u0 = static_cast<int>(tu), v0 = static_cast<int>(tv);
  const int u1 = (u0 + 1) % n, v1 = (v0 + 1) % n;
  const float a = static_cast<float>(tu - u0), b = static_cast<float>(tv - v0);
  const float* r0 = tex.ptr<float>(v0 % n);
  const float* r1 = tex.ptr<float>(v1);
  return (1 - b) * ((1 - a) * r0[u0 % n] + a * r0[u1]) + b * ((1 - a) * r1[u0 % n] + a * r1[u1]);
}

/** The world point seen at pixel (u, v) of a camera at camera_pose (false: sky or fog). */
inline bool ray_hit(const Scene& s, const satloc::odometry::StereoCamera& cam, const Eigen::Isometry3d& camera_pose,
                    double u, double v, Eigen::Vector3d& world) {
  const Eigen::Vector3d dir = camera_pose.linear() * Eigen::Vector3d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
  const Eigen::Vector3d o = camera_pose.translation();
  double best = 1e30;
  for (const TexturedPlane& p : s.planes) {
    const double denom = p.normal.dot(dir);
    if (std::abs(denom) < 1e-9) continue;
    const double t = (p.offset - p.normal.dot(o)) / denom;
    if (t > 0 && t < best) best = t;
  }
  if (best * dir.norm() >= s.max_range_m) return false;
  world = o + best * dir;
  return true;
}

/** Renders the view of a camera whose pose in the world is camera_pose (z forward, y down). */
inline cv::Mat render(const Scene& s, const satloc::odometry::StereoCamera& cam, cv::Size size,
                      const Eigen::Isometry3d& camera_pose) {
  cv::Mat img(size, CV_8UC1);
  const Eigen::Matrix3d R = camera_pose.linear();
  const Eigen::Vector3d o = camera_pose.translation();
  for (int v = 0; v < size.height; ++v) {
    auto* row = img.ptr<unsigned char>(v);
    for (int u = 0; u < size.width; ++u) {
      const Eigen::Vector3d dir = R * Eigen::Vector3d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      double best = 1e30;
      const TexturedPlane* hit = nullptr;
      for (const TexturedPlane& p : s.planes) {
        const double denom = p.normal.dot(dir);
        if (std::abs(denom) < 1e-9) continue;
        const double t = (p.offset - p.normal.dot(o)) / denom;
        if (t > 0 && t < best) { best = t; hit = &p; }
      }
      float value = 170.f;  // sky / fog
      if (hit != nullptr && best * dir.norm() < s.max_range_m) {
        const Eigen::Vector3d q = o + best * dir - hit->origin;
        value = 20.f + sample(s.textures[static_cast<std::size_t>(hit->texture)], q.dot(hit->axis_u) / s.texel_m, q.dot(hit->axis_v) / s.texel_m);
      }
      row[u] = cv::saturate_cast<unsigned char>(value);
    }
  }
  return img;
}

/** Renders the left and right images of a rig whose left camera has pose camera_pose. */
inline std::pair<cv::Mat, cv::Mat> render_pair(const Scene& s, const satloc::odometry::StereoCamera& cam,
                                               cv::Size size, const Eigen::Isometry3d& camera_pose) {
  Eigen::Isometry3d right = camera_pose;
  right.translation() += camera_pose.linear() * Eigen::Vector3d(cam.baseline, 0, 0);
  return {render(s, cam, size, camera_pose), render(s, cam, size, right)};
}

/** The BumbleBee2 preset at 1024x768 (DESIGN §6): f = 817 px, B = 0.12 m. */
inline satloc::odometry::StereoCamera bumblebee2() {
  satloc::odometry::StereoCamera c;
  c.fx = c.fy = 817.0;
  c.cx = 511.5;
  c.cy = 383.5;
  c.baseline = 0.12;
  return c;
}

/** A camera increment: forward z (m), lateral x (m), yaw about the camera's -y axis (deg, left positive). */
inline Eigen::Isometry3d increment(double forward, double lateral, double yaw_deg) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(-yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(lateral, 0, forward);
  return T;
}

}  // namespace satloc_test
