#include "satloc/pf/saved_pose.h"

#include <yaml-cpp/yaml.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "satloc/pf/trajectory_io.h"

namespace satloc::pf {
namespace {

double wrap(double a) { return std::atan2(std::sin(a), std::cos(a)); }

Pose2 compose(const Pose2& a, const Pose2& b) {
  const double c = std::cos(a.theta), s = std::sin(a.theta);
  return {a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, wrap(a.theta + b.theta)};
}

Pose2 inverse(const Pose2& a) {
  const double c = std::cos(a.theta), s = std::sin(a.theta);
  return {-c * a.x - s * a.y, s * a.x - c * a.y, wrap(-a.theta)};
}

bool finite(const Pose2& p) { return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.theta); }

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}

double number(const YAML::Node& root, const std::string& key) {
  const YAML::Node n = root[key];
  require(n && n.IsScalar(), "field '" + key + "' is missing or not a number");
  try {
    return n.as<double>();
  } catch (const YAML::Exception&) {
    throw std::invalid_argument("field '" + key + "' is not a number: '" + n.Scalar() + "'");
  }
}

std::vector<double> numbers(const YAML::Node& n, const std::string& key, std::size_t size) {
  require(n.IsSequence() && n.size() == size,
          "field '" + key + "' must be a list of " + std::to_string(size) + " numbers");
  std::vector<double> out;
  try {
    for (const auto& v : n) out.push_back(v.as<double>());
  } catch (const YAML::Exception&) {
    throw std::invalid_argument("field '" + key + "' holds something that is not a number");
  }
  return out;
}

}  // namespace

SavedPose snapshot(const Localizer& localizer) {
  SavedPose s;
  s.stamp = localizer.filter().stamp();
  s.pose = localizer.online();
  s.cov = localizer.onlineCovariance();
  const Particles& P = localizer.filter().particles();
  const std::vector<double> w = localizer.filter().weights();
  double v = 0.0;
  for (std::size_t i = 0; i < P.size(); ++i) v += w[i] * P.v[i];
  s.speed_mps = std::max(0.0, v);
  return s;
}

void validate(const SavedPose& s) {
  require(std::isfinite(s.stamp) && s.stamp >= 0.0, "stamp must be a finite time >= 0");
  require(finite(s.pose), "x, y and yaw must be finite");
  require(s.cov.allFinite() && (s.cov - s.cov.transpose()).cwiseAbs().maxCoeff() <= 1e-9 * (1.0 + s.cov.norm()),
          "covariance must be finite and symmetric");
  require(s.cov.llt().info() == Eigen::Success, "covariance must be positive definite");
  require(std::isfinite(s.speed_mps) && s.speed_mps >= 0.0, "speed must be finite and >= 0");
  require(!s.odom || finite(*s.odom), "odom must be finite");
}

std::string formatSavedPose(const SavedPose& s) {
  std::ostringstream out;
  out.precision(17);
  out << "# pf_localizer's last saved pose (map frame; see resume in config/pf_localizer.yaml)\n"
      << "stamp: " << s.stamp << "\nx: " << s.pose.x << "\ny: " << s.pose.y << "\nyaw: " << s.pose.theta
      << "\ncovariance: [";
  for (int i = 0; i < 9; ++i) out << (i ? ", " : "") << s.cov(i / 3, i % 3);
  out << "]\nspeed: " << s.speed_mps << "\n";
  if (s.odom) out << "odom: [" << s.odom->x << ", " << s.odom->y << ", " << s.odom->theta << "]\n";
  return out.str();
}

SavedPose parseSavedPose(const std::string& text) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(std::string("not YAML: ") + e.what());
  }
  require(root.IsMap(), "not a mapping of stamp, x, y, yaw, covariance, speed");
  SavedPose s;
  s.stamp = number(root, "stamp");
  s.pose = {number(root, "x"), number(root, "y"), number(root, "yaw")};
  require(static_cast<bool>(root["covariance"]), "field 'covariance' is missing");
  const std::vector<double> c = numbers(root["covariance"], "covariance", 9);
  for (int i = 0; i < 9; ++i) s.cov(i / 3, i % 3) = c[static_cast<std::size_t>(i)];
  s.speed_mps = number(root, "speed");
  if (root["odom"]) {
    const std::vector<double> o = numbers(root["odom"], "odom", 3);
    s.odom = Pose2{o[0], o[1], o[2]};
  }
  validate(s);
  return s;
}

void writeSavedPoseAtomic(const std::string& path, const SavedPose& saved) {
  writeFileAtomic(path, formatSavedPose(saved));
}

SavedPose readSavedPose(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  try {
    return parseSavedPose(text.str());
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
}

void validate(const ResumeParams& p) {
  require(p.max_age_s > 0.0, "resume_max_age must be > 0 (s)");
  require(p.sigma_growth_xy_mps >= 0.0 && p.sigma_growth_yaw_rps >= 0.0,
          "resume_sigma_growth_xy and resume_sigma_growth_yaw must be >= 0");
  require(p.dead_reckoning_share >= 0.0 && p.max_odom_speed_mps > 0.0,
          "dead_reckoning_share must be >= 0 and max_odom_speed_mps > 0");
}

ResumeStart resumeStart(const SavedPose& saved, double stamp, const std::optional<Pose2>& odom_now,
                        const ResumeParams& p) {
  ResumeStart r;
  r.age_s = stamp - saved.stamp;
  char why[160];
  if (r.age_s < 0.0) {
    std::snprintf(why, sizeof(why), "it was saved at %.3f, after the first frame (%.3f): it belongs to another run",
                  saved.stamp, stamp);
    throw std::invalid_argument(why);
  }
  if (r.age_s > p.max_age_s) {
    std::snprintf(why, sizeof(why), "it is %.1f s old, more than resume_max_age (%.1f s)", r.age_s, p.max_age_s);
    throw std::invalid_argument(why);
  }
  double extra_xy = p.sigma_growth_xy_mps * r.age_s;
  if (saved.odom && odom_now) {
    const Pose2 delta = compose(inverse(*saved.odom), *odom_now);
    r.moved_m = std::hypot(delta.x, delta.y);
    r.by_odom = r.moved_m <= p.max_odom_speed_mps * std::max(r.age_s, 0.1);
    if (r.by_odom) r.mean = compose(saved.pose, delta);
  }
  if (!r.by_odom) {
    r.moved_m = saved.speed_mps * r.age_s;
    r.mean = compose(saved.pose, Pose2{r.moved_m, 0.0, 0.0});
    extra_xy = std::hypot(extra_xy, p.dead_reckoning_share * r.moved_m);
  }
  // The saved heading's uncertainty swings the carried position sideways.
  const double lateral2 = saved.cov(2, 2) * r.moved_m * r.moved_m;
  const double extra_yaw = p.sigma_growth_yaw_rps * r.age_s;
  r.cov = saved.cov;
  r.cov.diagonal() += Eigen::Vector3d(extra_xy * extra_xy + lateral2, extra_xy * extra_xy + lateral2,
                                      extra_yaw * extra_yaw);
  r.speed_mps = saved.speed_mps;
  return r;
}

}  // namespace satloc::pf
