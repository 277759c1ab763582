#pragma once
/// @file
/// The integrity of the online estimate (issue 13): a protection radius, the radius around the
/// estimate within which the true position lies with 95 % and with 99 % probability, and the
/// lost flag beside it. The radius comes from the whole weighted cloud (so that a second mode
/// with weight counts, not only the active track's spread), never below what the estimate's own
/// covariance says, and it widens as the frame's likelihood falls below its average (LostMonitor's
/// drop): a cloud that has stopped explaining the observations is not trusted for its tightness.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "satloc/pf/motion.h"

namespace satloc::pf {

struct IntegrityParams {
  /// Multiplies the cloud's and the covariance's radii: a particle cloud that resampling keeps
  /// tight is narrower than the filter's true error. Calibrated on the worlds sweep (the share
  /// of frames whose error exceeds radius95 and radius99), never on one drive.
  double spread_gain = 1.0;
  double floor_m = 0.5;  ///< the radii are never smaller (the map's own registration error)
  /// The radii grow by the factor 1 + drop / drop_scale_nats while the fast average of the
  /// frame's log likelihood lies `drop` nats below its slow one (<= 0: no widening).
  double drop_scale_nats = 5.0;
};

/// @throws std::invalid_argument naming the first parameter out of its range.
void validate(const IntegrityParams& params);

/// One frame's integrity, as in OUT/integrity.csv.
struct Integrity {
  double stamp = 0.0;
  bool lost = false;
  double radius95_m = 0.0;
  double radius99_m = 0.0;
};

/// The radii around `center` that hold the shares `shares` (each in (0, 1]) of the weight of
/// the particles (weights normalized or not; none, or all zero: 0), from one sort.
std::vector<double> weightedRadii(const Particles& particles, const std::vector<double>& weights,
                                  const Eigen::Vector2d& center, const std::vector<double>& shares);

/// The radius holding the share p of a 2D Gaussian of covariance `xy` around its mean, taken
/// as isotropic at its largest standard deviation: sigma sqrt(-2 ln(1 - p)).
double gaussianRadius(const Eigen::Matrix2d& xy, double p);

/// The radii of a frame before its fit: spread_gain times the larger of the cloud's radius
/// around the estimate (`pose`) and the estimate's own covariance's (x, y, theta).
struct SpreadRadii {
  double r95_m = 0.0, r99_m = 0.0;
};
SpreadRadii spreadRadii(const Particles& particles, const std::vector<double>& weights, const Pose2& pose,
                        const Eigen::Matrix3d& covariance, const IntegrityParams& params);

/// The integrity of a frame from its spread and its fit (LostMonitor: lost, drop in nats):
/// the spread widened by the drop, never below floor_m.
Integrity protection(double stamp, const SpreadRadii& spread, bool lost, double drop, const IntegrityParams& params);

/// The covariance to publish: `covariance` with its x, y block widened (isotropically) until its
/// 95 % circle is radius95_m, so that a user of the pose's covariance alone sees the radius too.
Eigen::Matrix3d protectedCovariance(const Eigen::Matrix3d& covariance, double radius95_m);

/// OUT/integrity.csv: a header, then `stamp,lost,radius95_m,radius99_m` per row (lost 0 or 1),
/// written atomically. @throws std::runtime_error naming the file.
void writeIntegrityCsv(const std::string& path, const std::vector<Integrity>& rows);

}  // namespace satloc::pf
