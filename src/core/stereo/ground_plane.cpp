#include "satloc/stereo/ground_plane.h"

#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>

namespace satloc::stereo {
namespace {

const Eigen::Vector3d kUp(0.0, -1.0, 0.0);  // optical frame: y points down

double toDeg(double rad) { return rad * 180.0 / M_PI; }

// The least-squares plane of points: the centroid and the smallest-eigenvalue direction.
void refine(const std::vector<Eigen::Vector3d>& pts, GroundPlane& plane) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d n = eig.eigenvectors().col(0);
  if (n.dot(kUp) < 0.0) n = -n;
  plane.normal = n;
  plane.offset = -n.dot(mean);
}

}  // namespace

double GroundPlane::cameraHeight() const { return std::abs(offset); }

double GroundPlane::tiltDeg() const {
  return toDeg(std::acos(std::min(1.0, std::abs(normal.dot(kUp)))));
}

// PCL's SACSegmentation would do this, but satloc_core links no PCL; a 3-point RANSAC with
// a tilt gate and a least-squares refinement is short and keeps the fit deterministic.
GroundPlane fitGroundPlane(const std::vector<cv::Point3f>& points, const GroundPlaneFit& fit) {
  std::vector<Eigen::Vector3d> pts;
  for (const auto& p : points) {
    // Only points below the camera (y > 0) can be ground.
    if (p.z >= fit.min_depth && p.z <= fit.max_depth && p.y > 0.0f) pts.emplace_back(p.x, p.y, p.z);
  }
  GroundPlane best;
  if (pts.size() < 3) return best;
  std::mt19937 rng(fit.seed);
  std::uniform_int_distribution<size_t> pick(0, pts.size() - 1);
  const double cos_max = std::cos(fit.max_tilt_deg * M_PI / 180.0);
  auto count = [&](const Eigen::Vector3d& n, double d) {
    size_t c = 0;
    for (const auto& p : pts) c += std::abs(n.dot(p) + d) < fit.threshold;
    return c;
  };
  for (int it = 0; it < fit.iterations; ++it) {
    const Eigen::Vector3d& a = pts[pick(rng)];
    const Eigen::Vector3d& b = pts[pick(rng)];
    const Eigen::Vector3d& c = pts[pick(rng)];
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-9) continue;
    n.normalize();
    if (n.dot(kUp) < 0.0) n = -n;
    if (n.dot(kUp) < cos_max) continue;
    const double d = -n.dot(a);
    // The ground lies below the camera: the camera (origin) is on the normal's side.
    if (d <= 0.0) continue;
    const size_t c_in = count(n, d);
    if (c_in > best.inliers) {
      best.normal = n;
      best.offset = d;
      best.inliers = c_in;
    }
  }
  if (best.inliers < 3) return GroundPlane();
  std::vector<Eigen::Vector3d> in;
  for (const auto& p : pts)
    if (std::abs(best.normal.dot(p) + best.offset) < fit.threshold) in.push_back(p);
  refine(in, best);
  best.inliers = count(best.normal, best.offset);
  return best;
}

}  // namespace satloc::stereo
