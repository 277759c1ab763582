#include "satloc/pf/estimate.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace satloc::pf {
namespace {

double wrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

// The weighted mean and covariance of the particles within radius of (cx, cy) that are not
// yet taken by a heavier mode; marks them taken.
Mode gatherMode(const Particles& P, const std::vector<double>& w, double cx, double cy, double radius,
                std::vector<char>* taken) {
  Mode m;
  double sw = 0.0, sx = 0.0, sy = 0.0, sc = 0.0, ss = 0.0;
  std::vector<std::size_t> members;
  for (std::size_t i = 0; i < P.size(); ++i) {
    if ((*taken)[i]) continue;
    const double dx = P.x[i] - cx, dy = P.y[i] - cy;
    if (dx * dx + dy * dy > radius * radius) continue;
    members.push_back(i);
    sw += w[i];
    sx += w[i] * P.x[i];
    sy += w[i] * P.y[i];
    sc += w[i] * std::cos(P.theta[i]);
    ss += w[i] * std::sin(P.theta[i]);
  }
  m.weight = sw;
  if (sw <= 0.0) return m;
  m.mean = {sx / sw, sy / sw, std::atan2(ss, sc)};
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (std::size_t i : members) {
    (*taken)[i] = 1;
    const Eigen::Vector3d d(P.x[i] - m.mean.x, P.y[i] - m.mean.y, wrapAngle(P.theta[i] - m.mean.theta));
    cov += w[i] * d * d.transpose();
  }
  m.covariance = cov / sw;
  return m;
}

}  // namespace

std::vector<Mode> extractModes(const Particles& P, const std::vector<double>& w, const ModeParams& params) {
  // Seeds: the heaviest cells of a coarse grid; each mode gathers the particles around the
  // weighted centre of its seed cell (so a mode split by a cell border stays one mode).
  struct Cell { double w = 0, x = 0, y = 0; };
  std::unordered_map<int64_t, Cell> cells;
  for (std::size_t i = 0; i < P.size(); ++i) {
    const int64_t key = (static_cast<int64_t>(std::floor(P.x[i] / params.cell_m)) << 32) ^
                        (static_cast<int64_t>(std::floor(P.y[i] / params.cell_m)) & 0xFFFFFFFF);
    Cell& c = cells[key];
    c.w += w[i];
    c.x += w[i] * P.x[i];
    c.y += w[i] * P.y[i];
  }
  std::vector<Cell> seeds;
  for (const auto& kv : cells) {
    if (kv.second.w > 0.0) seeds.push_back(kv.second);
  }
  std::sort(seeds.begin(), seeds.end(), [](const Cell& a, const Cell& b) { return a.w > b.w; });
  std::vector<Mode> modes;
  std::vector<char> taken(P.size(), 0);
  for (const Cell& c : seeds) {
    if (static_cast<int>(modes.size()) >= params.max_modes) break;
    const double cx = c.x / c.w, cy = c.y / c.w;
    bool near = false;
    for (const Mode& m : modes) near |= std::hypot(m.mean.x - cx, m.mean.y - cy) < params.radius_m;
    if (near) continue;
    Mode m = gatherMode(P, w, cx, cy, params.radius_m, &taken);
    if (m.weight > 0.0) modes.push_back(m);
  }
  std::sort(modes.begin(), modes.end(), [](const Mode& a, const Mode& b) { return a.weight > b.weight; });
  return modes;
}

void ModeTracker::reset() {
  tracks_.clear();
  active_ = -1;
  challenger_id_ = -1;
  challenger_frames_ = 0;
}

void ModeTracker::update(const OdometryStep& step, const std::vector<Mode>& modes) {
  const ModeParams& p = params_;
  // Prediction: each track moves by the VO step (the particles' motion model, noise-free).
  Eigen::Matrix3d Q = Eigen::Vector3d(p.process_xy_m * p.process_xy_m, p.process_xy_m * p.process_xy_m,
                                      p.process_theta_rad * p.process_theta_rad).asDiagonal();
  for (Track& t : tracks_) {
    const double th = t.state.z() + step.dtheta_obs;
    t.state += Eigen::Vector3d(step.dd_obs * std::cos(th), step.dd_obs * std::sin(th), step.dtheta_obs);
    t.state.z() = wrapAngle(t.state.z());
    Eigen::Matrix3d F = Eigen::Matrix3d::Identity();
    F(0, 2) = -step.dd_obs * std::sin(th);
    F(1, 2) = step.dd_obs * std::cos(th);
    t.cov = F * t.cov * F.transpose() + Q;
    t.weight = 0.0;
    ++t.missed;
  }
  // Update: each mode (heaviest first) corrects the nearest unclaimed track within the gate.
  std::vector<char> claimed(tracks_.size(), 0);
  const Eigen::Vector3d floor(p.measurement_floor_m * p.measurement_floor_m,
                              p.measurement_floor_m * p.measurement_floor_m,
                              p.measurement_floor_rad * p.measurement_floor_rad);
  for (const Mode& m : modes) {
    const Eigen::Vector3d z(m.mean.x, m.mean.y, m.mean.theta);
    int best = -1;
    double best_d = p.gate_m;
    for (std::size_t k = 0; k < tracks_.size(); ++k) {
      const double d = std::hypot(tracks_[k].state.x() - z.x(), tracks_[k].state.y() - z.y());
      if (!claimed[k] && d < best_d) best = static_cast<int>(k), best_d = d;
    }
    Eigen::Matrix3d R = m.covariance;
    R.diagonal() = R.diagonal().cwiseMax(floor);
    if (best < 0) {
      tracks_.push_back({z, R, m.weight, 0, next_id_++});
      claimed.push_back(1);
      continue;
    }
    Track& t = tracks_[best];
    claimed[best] = 1;
    Eigen::Vector3d innovation = z - t.state;
    innovation.z() = wrapAngle(innovation.z());
    const Eigen::Matrix3d K = t.cov * (t.cov + R).inverse();
    t.state += K * innovation;
    t.state.z() = wrapAngle(t.state.z());
    t.cov = (Eigen::Matrix3d::Identity() - K) * t.cov;
    t.weight = m.weight;
    t.missed = 0;
  }
  const int active_id = active_ >= 0 ? tracks_[active_].id : -1;
  tracks_.erase(std::remove_if(tracks_.begin(), tracks_.end(), [&](const Track& t) { return t.missed > p.max_missed; }),
                tracks_.end());
  switchActive(active_id);
}

void ModeTracker::switchActive(int active_id) {
  const ModeParams& p = params_;
  active_ = -1;
  for (std::size_t k = 0; k < tracks_.size(); ++k) {
    if (tracks_[k].id == active_id) active_ = static_cast<int>(k);
  }
  if (tracks_.empty()) return;
  int heaviest = 0;
  for (std::size_t k = 1; k < tracks_.size(); ++k) {
    if (tracks_[k].weight > tracks_[heaviest].weight) heaviest = static_cast<int>(k);
  }
  if (active_ < 0) {  // first frame, or the active track died: take the heaviest
    active_ = heaviest;
    if (active_id >= 0) ++switches_;
    challenger_frames_ = 0;
    return;
  }
  // Switching rule: only a track that outweighs the active one by switch_ratio for
  // switch_frames consecutive frames takes over, so near-ties never make the output jump.
  const Track& h = tracks_[heaviest];
  if (heaviest != active_ && h.weight > p.switch_ratio * tracks_[active_].weight) {
    challenger_frames_ = h.id == challenger_id_ ? challenger_frames_ + 1 : 1;
    challenger_id_ = h.id;
    if (challenger_frames_ >= p.switch_frames) {
      active_ = heaviest;
      challenger_frames_ = 0;
      ++switches_;
    }
  } else {
    challenger_frames_ = 0;
  }
}

Pose2 ModeTracker::pose() const {
  if (active_ < 0) return {};
  const Eigen::Vector3d& s = tracks_[active_].state;
  return {s.x(), s.y(), s.z()};
}

Eigen::Matrix3d ModeTracker::covariance() const {
  return active_ < 0 ? Eigen::Matrix3d::Identity() : tracks_[active_].cov;
}

}  // namespace satloc::pf
