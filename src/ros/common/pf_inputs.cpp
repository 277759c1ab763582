#include "satloc/ros/pf_inputs.h"

#include <cmath>
#include <stdexcept>

namespace satloc {

double wrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

double yawOf(const geometry_msgs::Quaternion& q) {
  return std::atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z));
}

pf::Pose2 compose(const pf::Pose2& a, const pf::Pose2& b) {
  const double c = std::cos(a.theta), s = std::sin(a.theta);
  return {a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, wrapAngle(a.theta + b.theta)};
}

pf::Pose2 inverse(const pf::Pose2& a) {
  const double c = std::cos(a.theta), s = std::sin(a.theta);
  return {-c * a.x - s * a.y, s * a.x - c * a.y, -a.theta};
}

pf::OdometryStep stepBetween(const pf::Pose2& a, const pf::Pose2& b, double dt) {
  const pf::Pose2 d = compose(inverse(a), b);
  const double dist = std::hypot(d.x, d.y);
  return {dt, d.x < 0.0 ? -dist : dist, d.theta};
}

bool sameGeometry(const nav_msgs::MapMetaData& a, const nav_msgs::MapMetaData& b) {
  return a.width == b.width && a.height == b.height && std::abs(a.resolution - b.resolution) < 1e-6 &&
         std::abs(a.origin.position.x - b.origin.position.x) < 1e-6 &&
         std::abs(a.origin.position.y - b.origin.position.y) < 1e-6;
}

cv::Mat layerImage(const nav_msgs::OccupancyGrid& g, float scale, float unknown) {
  return pf::fromOccupancy(g.data, static_cast<int>(g.info.width), static_cast<int>(g.info.height), scale, unknown);
}

std::vector<Eigen::Vector2f> featurePoints(const nav_msgs::OccupancyGrid& g) {
  std::vector<Eigen::Vector2f> points;
  const double res = g.info.resolution, yaw = yawOf(g.info.origin.orientation);
  const double c = std::cos(yaw), s = std::sin(yaw);
  for (uint32_t r = 0; r < g.info.height; ++r) {
    for (uint32_t col = 0; col < g.info.width; ++col) {
      if (g.data[r * g.info.width + col] != 100) continue;
      const double u = (col + 0.5) * res, v = (r + 0.5) * res;
      points.emplace_back(static_cast<float>(g.info.origin.position.x + c * u - s * v),
                          static_cast<float>(g.info.origin.position.y + s * u + c * v));
    }
  }
  return points;
}

pf::PfMap pfMapFromLayers(const nav_msgs::OccupancyGrid& road_likelihood, const nav_msgs::OccupancyGrid& distance,
                          const nav_msgs::OccupancyGrid* road, double distance_max_m, double road_floor) {
  if (!sameGeometry(road_likelihood.info, distance.info) || (road && !sameGeometry(road_likelihood.info, road->info))) {
    throw std::invalid_argument("the map layers disagree in size, resolution or origin");
  }
  pf::PfMap map;
  const nav_msgs::MapMetaData& info = road_likelihood.info;
  map.grid.width = static_cast<int>(info.width);
  map.grid.height = static_cast<int>(info.height);
  map.grid.resolution = info.resolution;
  map.grid.origin = Eigen::Vector2d(info.origin.position.x, info.origin.position.y);
  // Cells are rounded to whole percent, so the floor of I_RD (0.001) comes in as 0.
  map.road_likelihood = cv::max(layerImage(road_likelihood, 0.01f, 0.0f), road_floor);
  map.distance_max_m = distance_max_m;
  const float dmax = static_cast<float>(distance_max_m);
  map.setFeatureDistance(layerImage(distance, dmax / 100.0f, dmax));
  if (road) {
    map.road = layerImage(*road, 1.0f, 0.0f) > 50.0f;
    map.indexRoad();
  }
  map.validate();
  return map;
}

}  // namespace satloc
