// satloc_pf_replay: pf_localizer's core on recorded inputs, without the rest of the chain, for
// tuning and ablations in seconds instead of a full localize run (bench/pf_replay.py drives it).
//
// Reads ~bag (vo/odometry, topview/features and the latched map/road_likelihood,
// map/satellite_features_distance, map/road of a localize run), takes every other parameter
// from its private namespace exactly as pf_localizer does (config/pf_localizer.yaml; ~init_pose
// for --init known), and writes trajectory_pf_{online,smoothed}.tum into ~out plus
// replay.json {"frames", "ms_median", "ms_p95"}. It needs a ROS master for the parameters only.
#include <nav_msgs/OccupancyGrid.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <ros/ros.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "pf_diagnose.h"
#include "satloc/maps/layers.h"
#include "satloc/pf/localizer.h"
#include "satloc/pf/lost_monitor.h"
#include "satloc/ros/pf_inputs.h"
#include "satloc/ros/pf_localizer_params.h"

using namespace satloc;

namespace {

struct Recording {
  nav_msgs::OccupancyGrid::ConstPtr layers[3];  // road_likelihood, satellite_features_distance, road
  nav_msgs::OccupancyGrid::ConstPtr satellite_features;  // the thresholded satellite (optional)
  std::vector<nav_msgs::Odometry::ConstPtr> odometry;
  std::vector<nav_msgs::OccupancyGrid::ConstPtr> features;
};

// The topic without the namespace localize runs the chain in ("/satloc/vo/odometry" -> "/vo/odometry"),
// so a recording from the root namespace and one from localize read the same. rosbag record keeps
// a relative name as it was given (localize.launch's recorder: "vo/odometry").
std::string withoutNamespace(const std::string& recorded) {
  const std::string topic = recorded.empty() || recorded[0] == '/' ? recorded : "/" + recorded;
  for (const char* name : {"/vo/odometry", "/topview/features", "/map/"}) {
    const std::size_t at = topic.find(name);
    if (at != std::string::npos) return topic.substr(at);
  }
  return topic;
}

Recording readBag(const std::string& path) {
  const char* layer_topics[3] = {"/map/road_likelihood", "/map/satellite_features_distance", "/map/road"};
  Recording rec;
  rosbag::Bag bag(path, rosbag::bagmode::Read);
  for (const rosbag::MessageInstance& m : rosbag::View(bag)) {
    const std::string topic = withoutNamespace(m.getTopic());
    if (topic == "/vo/odometry") {
      if (auto o = m.instantiate<nav_msgs::Odometry>()) rec.odometry.push_back(o);
    } else if (topic == "/topview/features") {
      if (auto f = m.instantiate<nav_msgs::OccupancyGrid>()) rec.features.push_back(f);
    } else if (topic == "/map/satellite_features") {
      if (!rec.satellite_features) rec.satellite_features = m.instantiate<nav_msgs::OccupancyGrid>();
    } else {
      for (int i = 0; i < 3; ++i) {
        if (topic == layer_topics[i] && !rec.layers[i]) rec.layers[i] = m.instantiate<nav_msgs::OccupancyGrid>();
      }
    }
  }
  if (!rec.layers[0] || (!rec.layers[1] && !rec.satellite_features)) {
    throw std::runtime_error(path + ": no map/road_likelihood, or neither map/satellite_features_distance nor "
                             "map/satellite_features");
  }
  if (rec.odometry.size() < 2) throw std::runtime_error(path + ": fewer than two vo/odometry messages");
  return rec;
}

pf::Pose2 planar(const nav_msgs::Odometry& o) {
  return {o.pose.pose.position.x, o.pose.pose.position.y, yawOf(o.pose.pose.orientation)};
}

// The top view of the frame at `stamp` (within tolerance), as pf_localizer pairs them; null if none.
const nav_msgs::OccupancyGrid* matchFeatures(const Recording& rec, double stamp, double tol, std::size_t* cursor) {
  while (*cursor < rec.features.size() && rec.features[*cursor]->header.stamp.toSec() < stamp - tol) ++*cursor;
  if (*cursor < rec.features.size() && rec.features[*cursor]->header.stamp.toSec() <= stamp + tol) {
    return rec.features[(*cursor)++].get();
  }
  return nullptr;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5)];
}

void writeFrame(std::ostream& csv, const pf::FrameInput& in, const pf::Localizer& loc, double ms_frame) {
  const pf::ParticleFilter& f = loc.filter();
  const pf::Particles& P = f.particles();
  const std::vector<double> w = f.weights();
  double mx = 0.0, my = 0.0, mv = 0.0, ms = 0.0, ms2 = 0.0;
  for (std::size_t i = 0; i < P.size(); ++i) {
    mx += w[i] * P.x[i], my += w[i] * P.y[i], mv += w[i] * P.v[i];
    ms += w[i] * P.vo_scale[i], ms2 += w[i] * P.vo_scale[i] * P.vo_scale[i];
  }
  const pf::Pose2 o = loc.online(), h = P.pose(f.heaviest());
  csv << std::fixed << in.stamp << "," << o.x << "," << o.y << "," << o.theta << "," << mx << "," << my << "," << h.x
      << "," << h.y << "," << f.stats().ess << "," << P.size() << "," << in.top_view.size() << ","
      << f.stats().hypotheses << "," << (loc.globalPhase() ? 1 : 0) << "," << ms_frame << "," << mv << "," << ms << ","
      << std::sqrt(std::max(0.0, ms2 - ms * ms)) << "," << in.step.dd_obs / std::max(in.step.dt, 1e-9) << "\n";
}

// hypotheses.csv: every `every` frames, the ten heaviest hypotheses of the particle set (as the
// hypothesis-keeping resampling groups them), for judging a global localization against the truth.
void writeHypotheses(std::ostream& csv, double stamp, const pf::Localizer& loc) {
  const pf::Particles& P = loc.filter().particles();
  const std::vector<double> w = loc.filter().weights();
  int count = 0;
  const std::vector<int32_t> label = pf::labelHypotheses(P, 5.0, 0.7854, &count);
  struct Sum { double w = 0, x = 0, y = 0, c = 0, s = 0; std::size_t n = 0; };
  std::vector<Sum> sums(count);
  for (std::size_t i = 0; i < P.size(); ++i) {
    Sum& h = sums[label[i]];
    h.w += w[i], h.x += w[i] * P.x[i], h.y += w[i] * P.y[i], ++h.n;
    h.c += w[i] * std::cos(P.theta[i]), h.s += w[i] * std::sin(P.theta[i]);
  }
  std::sort(sums.begin(), sums.end(), [](const Sum& a, const Sum& b) { return a.w > b.w; });
  for (std::size_t k = 0; k < std::min<std::size_t>(10, sums.size()); ++k) {
    const Sum& h = sums[k];
    if (h.w <= 0.0) break;
    csv << std::fixed << stamp << "," << k << "," << std::scientific << h.w << std::fixed << "," << h.n << ","
        << h.x / h.w << "," << h.y / h.w << "," << std::atan2(h.s, h.c) << "\n";
  }
}

int run(const ros::NodeHandle& pnh) {
  std::string bag, out;
  if (!pnh.getParam("bag", bag) || !pnh.getParam("out", out)) {
    std::cerr << "satloc_pf_replay: set ~bag (recorded inputs) and ~out (results folder)\n";
    return 2;
  }
  PfLocalizerParams params;
  readPfLocalizerParams(pnh, &params);
  const Recording rec = readBag(bag);
  pf::Localizer loc(params.core);
  // The recorded I_MDT is what the node used (in percent of the run's distance_max_m, ~recorded_
  // distance_max_m: localize.launch's 2 m), so the replay follows the node. It is recomputed from
  // the thresholded satellite for another distance_max_m (one recording serves every clip), or
  // when the recorder missed the latched distance layer.
  double recorded_max = 2.0;
  pnh.param("recorded_distance_max_m", recorded_max, recorded_max);
  const bool recompute = !rec.layers[1] || std::abs(params.distance_max_m - recorded_max) > 1e-9;
  const nav_msgs::OccupancyGrid& distance = rec.layers[1] ? *rec.layers[1] : *rec.satellite_features;
  auto map = std::make_shared<pf::PfMap>(pfMapFromLayers(*rec.layers[0], distance, rec.layers[2].get(),
                                                        recompute ? params.distance_max_m : recorded_max,
                                                        params.road_floor));
  if (recompute) {
    if (!rec.satellite_features || !sameGeometry(rec.satellite_features->info, rec.layers[0]->info)) {
      throw std::runtime_error(bag + ": no map/satellite_features of the layers' geometry to recompute I_MDT from "
                               "(distance_max_m " + std::to_string(params.distance_max_m) + " m, recorded " +
                               std::to_string(recorded_max) + " m)");
    }
    const cv::Mat features = layerImage(*rec.satellite_features, 1.0f, 0.0f) > 50.0f;
    map->setFeatureDistance(maps::distanceToMask(features, map->grid.resolution, params.distance_max_m));
  }
  loc.setMap(map);
  const double t0 = rec.odometry[0]->header.stamp.toSec();
  if (params.init_mode == "global") {
    loc.initGlobal(t0, params.init_speed_mps, static_cast<std::size_t>(params.particles_global));
  } else if (params.init_pose) {
    const Eigen::Vector3d sd(params.init_sigma_xy_m, params.init_sigma_xy_m, params.init_sigma_yaw_rad);
    loc.initKnown(t0, *params.init_pose, sd.cwiseProduct(sd).asDiagonal(), params.init_speed_mps,
                  static_cast<std::size_t>(params.particles_known));
  } else {
    std::cerr << "satloc_pf_replay: init_mode known needs ~init_pose [x, y, yaw]\n";
    return 2;
  }
  std::vector<double> ms;
  pf::LostMonitor lost(params.lost);
  std::size_t cursor = 0;
  int dump_every = 0;  // ~dump_hypotheses: write hypotheses.csv every this many frames (0: never)
  pnh.param("dump_hypotheses", dump_every, 0);
  std::ofstream hyp_csv;
  if (dump_every > 0) {
    hyp_csv.open(out + "/hypotheses.csv");
    hyp_csv << "stamp,rank,share,count,x,y,theta\n";
  }
  // ~truth_tum (the dataset's ground truth): diagnose.csv every ~diagnose_every frames (see
  // pf_diagnose.h), with the factors at ~compare_tum's pose too when given.
  std::string truth_path, compare_path;
  int diagnose_every = 5;
  pnh.param("truth_tum", truth_path, std::string());
  pnh.param("compare_tum", compare_path, std::string());
  pnh.param("diagnose_every", diagnose_every, 5);
  std::optional<mapping::Trajectory> truth, compare;
  std::ofstream diag_csv;
  if (!truth_path.empty()) {
    truth = mapping::Trajectory::readTum(truth_path);
    if (!compare_path.empty()) compare = mapping::Trajectory::readTum(compare_path);
    diag_csv.open(out + "/diagnose.csv");
    bench::writeDiagnoseHeader(diag_csv);
  }
  // frames.csv: per frame, the online estimate, the weighted mean and the heaviest particle, the
  // weighted mean speed, VO scale factor (and its std dev) and the VO speed.
  std::ofstream csv(out + "/frames.csv");
  csv << "stamp,online_x,online_y,online_theta,mean_x,mean_y,heavy_x,heavy_y,ess,count,points,hypotheses,global,ms,mean_v,mean_s,sd_s,vo_v\n";
  int max_frames = 0;  // ~max_frames: stop after this many frames (0: all), e.g. the first 60 s
  pnh.param("max_frames", max_frames, 0);
  for (std::size_t k = 1; k < rec.odometry.size(); ++k) {
    if (max_frames > 0 && ms.size() >= static_cast<std::size_t>(max_frames)) break;
    pf::FrameInput in;
    in.stamp = rec.odometry[k]->header.stamp.toSec();
    const double dt = in.stamp - rec.odometry[k - 1]->header.stamp.toSec();
    if (!(dt > 0.0)) continue;
    in.step = stepBetween(planar(*rec.odometry[k - 1]), planar(*rec.odometry[k]), dt);
    // The node's rule (a VO restart is marked by twist covariance -1).
    if (!pf::untrustedStep(in.step, rec.odometry[k]->twist.covariance[0] < 0.0, params.vo_limits).empty()) {
      in.step = {dt, 0.0, 0.0, false};
    }
    if (const auto* f = matchFeatures(rec, in.stamp, params.stamp_tolerance_s, &cursor)) in.top_view = featurePoints(*f);
    const auto start = std::chrono::steady_clock::now();
    loc.update(in);
    // As the node: lost by the likelihood's fall or the global phase, in integrity.csv (no
    // relocalization: lost_relocalize is the node's).
    const pf::FrameStats& s = loc.filter().stats();
    lost.update(in.stamp, s.log_mean_likelihood, loc.cloudSigma(), !loc.globalPhase(), s.recovery_particles);
    loc.setFit(lost.lost() || loc.globalPhase(), lost.drop());
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    writeFrame(csv, in, loc, ms.back());
    if (truth && diagnose_every > 0 && ms.size() % static_cast<std::size_t>(diagnose_every) == 0) {
      if (const auto t = bench::planarAt(*truth, in.stamp)) {
        const std::optional<pf::Pose2> c = compare ? bench::planarAt(*compare, in.stamp) : std::nullopt;
        bench::writeDiagnoseRow(diag_csv, in.stamp, loc.filter(), *t, in.top_view, c);
      }
    }
    if (dump_every > 0 && ms.size() % static_cast<std::size_t>(dump_every) == 0) writeHypotheses(hyp_csv, in.stamp, loc);
  }
  loc.writeTrajectories(out + "/trajectory_pf_online.tum", out + "/trajectory_pf_smoothed.tum", out + "/integrity.csv");
  std::ofstream(out + "/replay.json") << "{\"frames\": " << ms.size() << ", \"ms_median\": " << percentile(ms, 0.5)
                                      << ", \"ms_p95\": " << percentile(ms, 0.95) << "}\n";
  std::cout << "satloc_pf_replay: " << ms.size() << " frames, median " << percentile(ms, 0.5) << " ms\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "pf_replay", ros::init_options::NoSigintHandler);
  try {
    return run(ros::NodeHandle("~"));
  } catch (const std::exception& e) {
    std::cerr << "satloc_pf_replay: " << e.what() << "\n";
    return 1;
  }
}
