#include "satloc/odometry/motion.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Cholesky>

namespace satloc {
namespace odometry {
namespace {

constexpr double kMinDepth = 0.3;  // m; nearer than this at t, a point is not trusted

// The fit works on the point transform X_t = R X_{t-1} + t (the inverse of the camera
// increment), as libviso2 does, so each residual depends on one transformed point only.
struct PointTransform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

struct Problem {
  const StereoCamera& camera;
  std::vector<Eigen::Vector3d> points;       // triangulated at t-1
  std::vector<Eigen::Vector4d> observations;  // (uL, vL, uR, vR) at t
  std::vector<Eigen::Matrix3d> point_cov;     // triangulation covariance per unit pixel variance
};

// Covariance of a triangulated point for unit pixel noise: a far point's depth is much
// less certain than its bearing, and treating it as exact would both reject good far
// points and make the fit's covariance far too optimistic.
Eigen::Matrix3d triangulation_covariance(const StereoCamera& c, const Eigen::Vector2d& l, const Eigen::Vector2d& r) {
  const double d = l.x() - r.x();
  const double z = c.fx * c.baseline / d;
  const double xn = (l.x() - c.cx) / c.fx, yn = (0.5 * (l.y() + r.y()) - c.cy) / c.fy;
  const double dz_dl = -z / d, dz_dr = z / d;
  Eigen::Matrix<double, 3, 4> J;  // d(X,Y,Z) / d(uL, vL, uR, vR)
  J << z / c.fx + xn * dz_dl, 0.0, xn * dz_dr, 0.0,
       yn * dz_dl, 0.5 * z / c.fy, yn * dz_dr, 0.5 * z / c.fy,
       dz_dl, 0.0, dz_dr, 0.0;
  return J * J.transpose();
}

// The whitening of one point's residual: its covariance (per unit pixel variance) is the
// observation noise at t plus the triangulation noise at t-1 carried through the motion.
Eigen::Matrix4d whitening(const Eigen::Matrix<double, 4, 3>& dproj_dX0, const Eigen::Matrix3d& point_cov) {
  const Eigen::Matrix4d C = Eigen::Matrix4d::Identity() + dproj_dX0 * point_cov * dproj_dX0.transpose();
  return Eigen::LLT<Eigen::Matrix4d>(C).matrixL().solve(Eigen::Matrix4d::Identity());
}

Eigen::Matrix<double, 4, 3> projection_jacobian(const StereoCamera& c, const Eigen::Vector3d& P) {
  const double iz = 1.0 / P.z();
  const double iz2 = iz * iz;
  Eigen::Matrix<double, 4, 3> dproj;
  dproj << c.fx * iz, 0.0, -c.fx * P.x() * iz2,
           0.0, c.fy * iz, -c.fy * P.y() * iz2,
           c.fx * iz, 0.0, -c.fx * (P.x() - c.baseline) * iz2,
           0.0, c.fy * iz, -c.fy * P.y() * iz2;
  return dproj;
}

// Accumulates J^T J, J^T r and the squared residuals over the given points (those in
// front of the camera); false when fewer than 3 points contribute.
// The 6 parameters are (dt, dw) of the left perturbation T <- (exp(dw), dt) * T.
bool normal_equations(const Problem& p, const std::vector<int>& idx, const PointTransform& T,
                      Matrix6d& JtJ, Vector6d& Jtr, double& ssr) {
  JtJ.setZero();
  Jtr.setZero();
  ssr = 0.0;
  int used = 0;
  const StereoCamera& c = p.camera;
  for (int i : idx) {
    const Eigen::Vector3d P = T.R * p.points[static_cast<std::size_t>(i)] + T.t;
    // A point (nearly) behind the camera after the motion is a wrong match or a wrong
    // hypothesis; its linearized whitening would make it look harmless, so it is left out.
    if (P.z() < kMinDepth) continue;
    const Eigen::Matrix<double, 4, 3> dproj = projection_jacobian(c, P);
    const Eigen::Matrix4d W = whitening(dproj * T.R, p.point_cov[static_cast<std::size_t>(i)]);
    Eigen::Matrix<double, 3, 6> dP;
    dP.leftCols<3>().setIdentity();
    dP.rightCols<3>() << 0.0, P.z(), -P.y(), -P.z(), 0.0, P.x(), P.y(), -P.x(), 0.0;  // -[P]x
    const Eigen::Matrix<double, 4, 6> J = W * dproj * dP;
    const Eigen::Vector4d r = W * (p.observations[static_cast<std::size_t>(i)] - project(c, P));
    JtJ.noalias() += J.transpose() * J;
    Jtr.noalias() += J.transpose() * r;
    ssr += r.squaredNorm();
    ++used;
  }
  return used >= 3;
}

// Gauss-Newton on the points idx; returns false on a degenerate or diverging fit.
bool gauss_newton(const Problem& p, const std::vector<int>& idx, int iterations, PointTransform& T) {
  Matrix6d JtJ;
  Vector6d Jtr;
  double ssr = 0.0;
  for (int it = 0; it < iterations; ++it) {
    if (!normal_equations(p, idx, T, JtJ, Jtr, ssr)) return false;
    Eigen::LDLT<Matrix6d> ldlt(JtJ);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
    const Vector6d dx = ldlt.solve(Jtr);
    if (!dx.allFinite()) return false;
    const Eigen::Vector3d w = dx.tail<3>();
    const double angle = w.norm();
    const Eigen::Matrix3d dR =
        angle > 0.0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    T.R = dR * T.R;
    T.t = dR * T.t + dx.head<3>();
    if (dx.norm() < 1e-12) break;
  }
  // Re-orthonormalize: many small rotations accumulate rounding.
  Eigen::Quaterniond q(T.R);
  T.R = q.normalized().toRotationMatrix();
  return T.t.allFinite();
}

std::vector<int> inliers_of(const Problem& p, const PointTransform& T, double threshold) {
  std::vector<int> inliers;
  const double thr2 = threshold * threshold;
  for (std::size_t i = 0; i < p.points.size(); ++i) {
    const Eigen::Vector3d P = T.R * p.points[i] + T.t;
    if (P.z() < kMinDepth) continue;
    const Eigen::Matrix4d W = whitening(projection_jacobian(p.camera, P) * T.R, p.point_cov[i]);
    if ((W * (p.observations[i] - project(p.camera, P))).squaredNorm() < thr2) inliers.push_back(static_cast<int>(i));
  }
  return inliers;
}

PointTransform from_increment(const Eigen::Isometry3d& increment) {
  const Eigen::Isometry3d inv = increment.inverse();
  PointTransform T;
  T.R = inv.linear();
  T.t = inv.translation();
  return T;
}

// RANSAC over minimal sets of 3 points; returns the best set's inliers.
std::vector<int> ransac(const Problem& p, const MotionParams& params, const PointTransform& start,
                        PointTransform& best) {
  const int n = static_cast<int>(p.points.size());
  std::mt19937 rng(params.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::vector<int> best_inliers;
  int needed = std::max(1, params.ransac_iterations);
  for (int it = 0; it < needed && it < params.ransac_iterations; ++it) {
    std::vector<int> sample(3);
    sample[0] = pick(rng);
    do { sample[1] = pick(rng); } while (sample[1] == sample[0]);
    do { sample[2] = pick(rng); } while (sample[2] == sample[0] || sample[2] == sample[1]);
    PointTransform T = start;
    if (!gauss_newton(p, sample, params.gauss_newton_iterations, T)) continue;
    std::vector<int> inliers = inliers_of(p, T, params.inlier_threshold_px);
    if (inliers.size() > best_inliers.size()) {
      best_inliers = std::move(inliers);
      best = T;
      const double w = static_cast<double>(best_inliers.size()) / n;
      const double miss = 1.0 - w * w * w;
      if (miss <= 1e-12) break;
      needed = static_cast<int>(std::ceil(std::log(1.0 - params.ransac_confidence) / std::log(miss)));
    }
  }
  return best_inliers;
}

}  // namespace

Eigen::Vector3d triangulate(const StereoCamera& c, const Eigen::Vector2d& left, const Eigen::Vector2d& right) {
  const double disparity = left.x() - right.x();
  const double z = c.fx * c.baseline / disparity;
  return {(left.x() - c.cx) * z / c.fx, (0.5 * (left.y() + right.y()) - c.cy) * z / c.fy, z};
}

Eigen::Vector4d project(const StereoCamera& c, const Eigen::Vector3d& P) {
  const double iz = 1.0 / P.z();
  const double v = c.fy * P.y() * iz + c.cy;
  return {c.fx * P.x() * iz + c.cx, v, c.fx * (P.x() - c.baseline) * iz + c.cx, v};
}

MotionEstimate estimate_motion(const std::vector<StereoMatch>& matches, const StereoCamera& camera,
                               const MotionParams& params, const Eigen::Isometry3d& guess) {
  MotionEstimate out;
  Problem p{camera, {}, {}, {}};
  std::vector<int> source;  // index into matches of each problem point
  for (std::size_t i = 0; i < matches.size(); ++i) {
    const StereoMatch& m = matches[i];
    if (m.left_prev.x() - m.right_prev.x() <= 0.0) continue;
    p.points.push_back(triangulate(camera, m.left_prev, m.right_prev));
    p.point_cov.push_back(triangulation_covariance(camera, m.left_prev, m.right_prev));
    p.observations.emplace_back(m.left_curr.x(), m.left_curr.y(), m.right_curr.x(), m.right_curr.y());
    source.push_back(static_cast<int>(i));
  }
  const int min_inliers = std::max(3, params.min_inliers);
  if (!camera.valid() || static_cast<int>(p.points.size()) < min_inliers) return out;

  const PointTransform start = from_increment(guess);
  PointTransform T = start;
  std::vector<int> inliers = ransac(p, params, start, T);
  // Refinement on all inliers, twice: the refined motion may admit a few more inliers.
  for (int round = 0; round < 2 && static_cast<int>(inliers.size()) >= min_inliers; ++round) {
    if (!gauss_newton(p, inliers, params.gauss_newton_iterations, T)) return out;
    inliers = inliers_of(p, T, params.inlier_threshold_px);
  }
  if (static_cast<int>(inliers.size()) < min_inliers) return out;
  if (!gauss_newton(p, inliers, params.gauss_newton_iterations, T)) return out;

  Matrix6d JtJ;
  Vector6d Jtr;
  double ssr = 0.0;
  if (!normal_equations(p, inliers, T, JtJ, Jtr, ssr)) return out;
  const double dof = 4.0 * static_cast<double>(inliers.size()) - 6.0;
  const double sigma2 = std::max(ssr / dof, 1e-12);  // floor: keeps a noise-free fit's covariance invertible
  // The point-transform perturbation d (left) equals minus the increment's right
  // perturbation, so its covariance carries over unchanged (same (x,y,z,r,p,y) order).
  out.covariance = sigma2 * JtJ.inverse();
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose());
  Eigen::Isometry3d point_transform = Eigen::Isometry3d::Identity();
  point_transform.linear() = T.R;
  point_transform.translation() = T.t;
  out.increment = point_transform.inverse();
  out.rms_px = std::sqrt(ssr / (4.0 * static_cast<double>(inliers.size())));
  out.inliers.reserve(inliers.size());
  for (int i : inliers) out.inliers.push_back(source[static_cast<std::size_t>(i)]);
  out.ok = true;
  return out;
}

}  // namespace odometry
}  // namespace satloc
