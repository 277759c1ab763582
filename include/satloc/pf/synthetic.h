#pragma once
/// @file
/// A synthetic road world for the particle filter's tests and benchmark: a grid of straight
/// roads with edge lines, dashed centre lines and scattered patches (the on-road features
/// of a thresholded satellite map), a drive along it, and the top views and VO steps a car
/// would observe there. The answers (true poses) are known by construction.

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <random>
#include <utility>
#include <vector>

#include "satloc/geo/grid_geometry.h"
#include "satloc/pf/motion.h"

namespace satloc::pf {

struct SyntheticWorldParams {
  double width_m = 200.0;
  double height_m = 200.0;
  double resolution = 0.25;       ///< m per pixel
  int roads_x = 3;                ///< north-south roads, evenly spread with a random jitter
  int roads_y = 3;                ///< east-west roads
  double road_width_m = 7.0;
  double dash_m = 3.0;            ///< centre line dash length (gap = 3 dashes)
  double patches_per_100m = 25.0; ///< random road patches (cracks, manholes) per 100 m of road
  uint64_t seed = 1;
};

struct SyntheticWorld {
  geo::GridGeometry grid;
  cv::Mat road;               ///< CV_8UC1, 255 on the road
  cv::Mat features;           ///< CV_8UC1, 255 on a feature
  std::vector<double> road_x; ///< map x of each north-south road's centre line
  std::vector<double> road_y; ///< map y of each east-west road's centre line
};

SyntheticWorld makeSyntheticWorld(const SyntheticWorldParams& params);

/// A drive: straight legs and arcs, each (length m, total heading change rad), from `start`.
struct SyntheticDrive {
  Pose2 start;
  std::vector<std::pair<double, double>> legs;
  double speed_mps = 10.0;
  double rate_hz = 10.0;
};

/// The true poses of `drive`, one per frame (the first is the start).
std::vector<Pose2> syntheticPoses(const SyntheticDrive& drive);

/// A drive east along the first east-west road from just past the first north-south road,
/// a left turn onto the second north-south road, and on north.
SyntheticDrive lDrive(const SyntheticWorld& world, double turn_radius_m = 8.0);

struct TopViewParams {
  double ahead_min_m = 2.0;     ///< the top view covers x in [ahead_min, ahead_max] ...
  double ahead_max_m = 30.0;
  double half_width_m = 10.0;   ///< ... and |y| <= half_width in base_link
  double keep = 0.7;            ///< share of the feature cells seen
  double outliers = 0.1;        ///< spurious cells added, as a share of those seen
  double jitter_m = 0.1;        ///< std dev of each cell's position error
};

/// The top view's feature cells (base_link metres) seen at `pose`.
std::vector<Eigen::Vector2f> syntheticTopView(const SyntheticWorld& world, const Pose2& pose,
                                              const TopViewParams& params, std::mt19937_64& rng);

/// The VO step between two true poses, with relative distance noise and heading noise and bias.
OdometryStep syntheticStep(const Pose2& from, const Pose2& to, double dt, double dist_sigma_rel,
                           double dtheta_sigma_rad, double dtheta_bias_rad, std::mt19937_64& rng);

}  // namespace satloc::pf

namespace satloc::pf {

struct LocalizerParams;

/// The errors of one localization run over a synthetic drive (per frame from frame 1).
struct SyntheticRun {
  std::vector<double> online_err_m, online_heading_err_rad;
  std::vector<double> smoothed_err_m;  ///< per frame from frame 0
  double vo_final_err_m = 0.0;         ///< VO alone, dead-reckoned from the true start
  std::size_t final_count = 0;         ///< particles at the end
  int recovery_particles = 0;          ///< injected over the run
  /// Frames from the start after which the online error stays below 5 m (DESIGN §4's
  /// convergence rule); the frame count if it never does.
  std::size_t converged_after_frames = 0;
};

/// Runs a Localizer over the L drive of a world made with `world_params` (its seed also
/// seeds the VO noise, the top views and the filter): `global` initialization, or a known
/// one 5 m and 4.6 degrees off the true start with sigma 5 m and 5 degrees. VO has 2 %
/// distance noise and 0.003 rad of heading noise plus a bias of 0.003 rad per frame.
SyntheticRun runSyntheticDrive(const SyntheticWorldParams& world_params, const LocalizerParams& params, bool global,
                               std::size_t count);

}  // namespace satloc::pf
