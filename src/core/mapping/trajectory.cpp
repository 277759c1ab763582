#include "satloc/mapping/trajectory.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "satloc/mapping/cloud_map.h"

namespace satloc::mapping {

Trajectory Trajectory::readTum(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw MappingError(path + ": cannot open the trajectory");
  Trajectory traj;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream words(line);
    double v[8];
    for (double& x : v) words >> x;
    if (!words || !std::all_of(v, v + 8, [](double x) { return std::isfinite(x); }))
      throw MappingError(path + ":" + std::to_string(number) + ": expected 8 finite numbers 't x y z qx qy qz qw'");
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (std::abs(q.norm() - 1.0) > 1e-3)
      throw MappingError(path + ":" + std::to_string(number) + ": the quaternion is not unit length");
    if (!traj.stamps_.empty() && v[0] <= traj.stamps_.back())
      throw MappingError(path + ":" + std::to_string(number) + ": stamps must increase");
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = q.normalized().toRotationMatrix();
    T.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    traj.add(v[0], T);
  }
  if (traj.empty()) throw MappingError(path + ": the trajectory has no pose");
  return traj;
}

void Trajectory::add(double stamp, const Eigen::Isometry3d& pose) {
  stamps_.push_back(stamp);
  poses_.push_back(pose);
}

std::optional<Eigen::Isometry3d> Trajectory::at(double stamp, double tolerance_s, double max_gap_s) const {
  if (stamps_.empty() || stamp < stamps_.front() - tolerance_s || stamp > stamps_.back() + tolerance_s)
    return std::nullopt;
  const auto it = std::lower_bound(stamps_.begin(), stamps_.end(), stamp);
  if (it == stamps_.begin()) return poses_.front();
  if (it == stamps_.end()) return poses_.back();
  const size_t i = static_cast<size_t>(it - stamps_.begin());
  const double t0 = stamps_[i - 1], t1 = stamps_[i];
  if (t1 - t0 > max_gap_s) return std::nullopt;
  const double s = (stamp - t0) / (t1 - t0);
  const Eigen::Quaterniond q0(poses_[i - 1].linear()), q1(poses_[i].linear());
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q0.slerp(s, q1).toRotationMatrix();
  T.translation() = (1.0 - s) * poses_[i - 1].translation() + s * poses_[i].translation();
  return T;
}

}  // namespace satloc::mapping
