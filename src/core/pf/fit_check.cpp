#include "satloc/pf/fit_check.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace satloc::pf {

namespace {

// A probe's ratio in one frame is at least this (nats): one odd frame (a probe off the map, a
// top view of a passing truck) cannot outweigh the sum of the others.
constexpr double kFloorNats = -50.0;

void require(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("fit check parameter ") + what);
}

}  // namespace

void validate(const FitCheckParams& p) {
  require(std::isfinite(p.radius_m) && p.radius_m >= 0.0, "radius_m must be >= 0");
  require(std::isfinite(p.step_m) && p.step_m > 0.0, "step_m must be > 0");
  require(p.radius_m / p.step_m <= 100.0, "radius_m / step_m must be <= 100 (the probes a frame)");
  require(std::isfinite(p.memory_frames) && p.memory_frames >= 1.0, "memory_frames must be >= 1");
  require(std::isfinite(p.contradiction_nats) && p.contradiction_nats > 0.0, "contradiction_nats must be > 0");
  require(std::isfinite(p.min_offset_m) && p.min_offset_m >= 0.0, "min_offset_m must be >= 0");
  require(std::isfinite(p.region_nats) && p.region_nats >= 0.0, "region_nats must be >= 0");
  require(p.points >= 0, "points must be >= 0 (0: the filter's own chamfer points)");
}

FitCheck::FitCheck(const FitCheckParams& params) : params_(params) {
  validate(params_);
  const int n = static_cast<int>(std::floor(params_.radius_m / params_.step_m + 1e-9));
  for (int i = -n; i <= n; ++i) {
    for (int j = -n; j <= n; ++j) {
      const Eigen::Vector2d d(i * params_.step_m, j * params_.step_m);
      if (d.norm() > 0.0 && d.norm() <= params_.radius_m + 1e-9) offsets_.push_back(d);
    }
  }
  sums_.assign(offsets_.size(), 0.0);
}

void FitCheck::reset() {
  std::fill(sums_.begin(), sums_.end(), 0.0);
  frames_ = 0;
  advantage_ = 0.0;
  margin_ = 0.0;
  best_offset_.setZero();
}

void FitCheck::update(const Pose2& estimate, const Score& score) {
  if (!params_.enabled || offsets_.empty()) return;
  const double here = score(estimate);
  if (!std::isfinite(here)) return;  // nothing to compare with: the frame does not count
  const double keep = 1.0 - 1.0 / params_.memory_frames;
  advantage_ = -1e300;
  for (std::size_t k = 0; k < offsets_.size(); ++k) {
    const double there = score(shifted(estimate, offsets_[k]));
    sums_[k] = keep * sums_[k] + (std::isfinite(there) ? std::max(kFloorNats, there - here) : kFloorNats);
    // The probes nearer than min_offset_m count for the region, never for a verdict.
    if (offsets_[k].norm() >= params_.min_offset_m && sums_[k] > advantage_) advantage_ = sums_[k], best_offset_ = offsets_[k];
  }
  double second = -1e300;
  for (std::size_t k = 0; k < offsets_.size(); ++k) {
    if (offsets_[k].norm() >= params_.min_offset_m && (offsets_[k] - best_offset_).norm() > params_.min_offset_m) {
      second = std::max(second, sums_[k]);
    }
  }
  if (advantage_ == -1e300) advantage_ = 0.0;  // no probe beyond min_offset_m: no verdict
  margin_ = second > -1e300 ? advantage_ - second : advantage_;
  ++frames_;
}

double FitCheck::regionRadius(double delta) const {
  if (!params_.enabled || frames_ == 0 || sums_.empty()) return 0.0;
  // The best of the estimate (0) and every probe, the near ones too.
  const double floor = std::max(0.0, *std::max_element(sums_.begin(), sums_.end())) - delta;
  double radius = 0.0;
  for (std::size_t k = 0; k < offsets_.size(); ++k) {
    if (sums_[k] >= floor) radius = std::max(radius, offsets_[k].norm());
  }
  return radius;
}

double FitCheck::doubtRadius() const {
  if (!params_.enabled || advantage_ <= 0.0) return 0.0;
  return best_offset_.norm() * std::min(1.0, advantage_ / params_.contradiction_nats);
}

}  // namespace satloc::pf
