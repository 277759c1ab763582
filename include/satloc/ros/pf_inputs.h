#pragma once
/// @file
/// The conversions from pf_localizer's input messages to the pf core's types, shared by the
/// node and the offline replay (bench/pf_replay.cpp), so that both feed the core alike.

#include <Eigen/Core>
#include <geometry_msgs/Quaternion.h>
#include <nav_msgs/OccupancyGrid.h>
#include <opencv2/core.hpp>
#include <vector>

#include "satloc/pf/motion.h"
#include "satloc/pf/pf_map.h"

namespace satloc {

double wrapAngle(double a);
double yawOf(const geometry_msgs::Quaternion& q);
pf::Pose2 compose(const pf::Pose2& a, const pf::Pose2& b);
pf::Pose2 inverse(const pf::Pose2& a);

/// The VO observation between two planar odom poses: signed distance along the earlier
/// heading's forward direction, and the yaw change.
pf::OdometryStep stepBetween(const pf::Pose2& a, const pf::Pose2& b, double dt);

/// True if two grids have the same size, resolution and origin.
bool sameGeometry(const nav_msgs::MapMetaData& a, const nav_msgs::MapMetaData& b);

/// A layer's cells as a north-up CV_32FC1 image (see pf::fromOccupancy).
cv::Mat layerImage(const nav_msgs::OccupancyGrid& g, float scale, float unknown);

/// The feature cells (value 100) of a top view as points in its frame (metres).
std::vector<Eigen::Vector2f> featurePoints(const nav_msgs::OccupancyGrid& g);

/// The filter's map from map_server's layers: I_RD (percent, floored at `road_floor`), I_MDT
/// (percent of `distance_max_m`) and the optional road mask (may be null).
/// @throws std::invalid_argument if the layers disagree in geometry or size.
pf::PfMap pfMapFromLayers(const nav_msgs::OccupancyGrid& road_likelihood, const nav_msgs::OccupancyGrid& distance,
                          const nav_msgs::OccupancyGrid* road, double distance_max_m, double road_floor);

}  // namespace satloc
