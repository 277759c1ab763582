// satloc_vo_replay: the core stereo odometry on a folder of rectified pairs, without ROS, for
// offline checks and timing. The folder comes from bench/vo_frames.py.
//
//   satloc_vo_replay --frames DIR --out TRAJ.tum [--stats STATS.txt] [--set key=value]...
//                    [--dump-matches DIR [--dump-frames A,B,...]]
//
// TRAJ.tum: the left camera in the first left camera frame (z forward), one line per pair.
// STATS.txt: "index stamp lost features matches inliers rms_px ms cpu_ms wide_retry" per pair
// (cpu_ms: the process CPU time of the frame, all threads; on a loaded machine ms measures the
// load; wide_retry: the wide search windows gave the fit).
// --dump-matches writes DIR/NNNNNN_matches.txt for the listed frames (all without a list):
// a header "# predicted wide_retry lost" and the prediction and the result increments (as
// 12 numbers of [R|t], row-major), then "uL0 vL0 uR0 vR0 uL1 vL1 uR1 vR1 inlier" per match.
// --set takes the keys of config/visual_odometry.yaml that tune the core.
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <map>
#include <stdexcept>
#include <sstream>
#include <string>
#include <algorithm>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "satloc/odometry/stereo_odometry.h"

using namespace satloc::odometry;

namespace {

using Setter = std::function<void(OdometryParams&, const std::string&)>;

std::map<std::string, Setter> setters() {
  std::map<std::string, Setter> s;
  s["detector"] = [](OdometryParams& p, const std::string& v) {
    if (v != "fast" && v != "min_eigen") throw std::invalid_argument("detector must be fast or min_eigen");
    p.features.detector = v == "fast" ? Detector::kFast : Detector::kMinEigen;
  };
  s["fast_threshold"] = [](OdometryParams& p, const std::string& v) { p.features.fast_threshold = std::stoi(v); };
  s["min_eigen_threshold"] = [](OdometryParams& p, const std::string& v) { p.features.min_eigen_threshold = std::stod(v); };
  s["bucket_size_px"] = [](OdometryParams& p, const std::string& v) { p.features.bucket_size_px = std::stoi(v); };
  s["bucket_max_features"] = [](OdometryParams& p, const std::string& v) { p.features.bucket_max_features = std::stoi(v); };
  s["max_disparity_px"] = [](OdometryParams& p, const std::string& v) { p.matching.max_disparity_px = std::stoi(v); };
  s["min_disparity_px"] = [](OdometryParams& p, const std::string& v) { p.matching.min_disparity_px = std::stod(v); };
  s["circle_tolerance_px"] = [](OdometryParams& p, const std::string& v) { p.matching.circle_tolerance_px = std::stod(v); };
  s["match_bucket_size_px"] = [](OdometryParams& p, const std::string& v) { p.matching.match_bucket_size_px = std::stoi(v); };
  s["match_bucket_max"] = [](OdometryParams& p, const std::string& v) { p.matching.match_bucket_max = std::stoi(v); };
  s["refine_window_px"] = [](OdometryParams& p, const std::string& v) { p.matching.refine_window_px = std::stoi(v); };
  s["refine_max_shift_px"] = [](OdometryParams& p, const std::string& v) { p.matching.refine_max_shift_px = std::stod(v); };
  s["max_descriptor_distance"] = [](OdometryParams& p, const std::string& v) { p.matching.max_descriptor_distance = std::stoi(v); };
  s["inlier_threshold_px"] = [](OdometryParams& p, const std::string& v) { p.motion.inlier_threshold_px = std::stod(v); };
  s["ransac_iterations"] = [](OdometryParams& p, const std::string& v) { p.motion.ransac_iterations = std::stoi(v); };
  s["min_inliers"] = [](OdometryParams& p, const std::string& v) { p.motion.min_inliers = std::stoi(v); };
  s["use_filtered_motion"] = [](OdometryParams& p, const std::string& v) { p.use_filtered_motion = v == "true"; };
  s["retry_window_fraction"] = [](OdometryParams& p, const std::string& v) { p.retry_window_fraction = std::stod(v); };
  s["predict_with_acceleration"] = [](OdometryParams& p, const std::string& v) { p.predict_with_acceleration = v == "true"; };
  s["predicted_search_radius_px"] = [](OdometryParams& p, const std::string& v) { p.matching.predicted_search_radius_px = std::stod(v); };
  s["use_prediction"] = [](OdometryParams& p, const std::string& v) { p.use_prediction = v == "true"; };
  return s;
}

struct Options {
  std::string frames, out, stats, dump;
  std::vector<std::string> sets;
  std::vector<int> dump_frames;
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
      return argv[++i];
    };
    if (a == "--frames") o.frames = next();
    else if (a == "--out") o.out = next();
    else if (a == "--stats") o.stats = next();
    else if (a == "--set") o.sets.push_back(next());
    else if (a == "--dump-matches") o.dump = next();
    else if (a == "--dump-frames") {
      std::stringstream list(next());
      for (std::string item; std::getline(list, item, ',');) o.dump_frames.push_back(std::stoi(item));
    }
    else throw std::invalid_argument("unknown option " + a);
  }
  if (o.frames.empty() || o.out.empty()) throw std::invalid_argument("--frames and --out are required");
  return o;
}

StereoCamera read_camera(const std::string& path) {
  const YAML::Node y = YAML::LoadFile(path);
  StereoCamera c;
  c.fx = y["fx"].as<double>();
  c.fy = y["fy"].as<double>();
  c.cx = y["cx"].as<double>();
  c.cy = y["cy"].as<double>();
  c.baseline = y["baseline"].as<double>();
  return c;
}

void write_rt(std::ostream& out, const Eigen::Isometry3d& T) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) out << ' ' << T.matrix()(r, c);
}

void dump_matches(const std::string& path, const FrameResult& r) {
  std::ofstream out(path);
  out << std::setprecision(9) << "# " << r.predicted << ' ' << r.wide_retry << ' ' << r.lost << "\n#";
  write_rt(out, r.prediction);
  out << "\n#";
  write_rt(out, r.increment);
  out << '\n' << std::setprecision(3) << std::fixed;
  std::vector<char> inlier(r.fit_matches.size(), 0);
  for (int i : r.fit_inliers) inlier[static_cast<std::size_t>(i)] = 1;
  for (std::size_t i = 0; i < r.fit_matches.size(); ++i) {
    const StereoMatch& m = r.fit_matches[i];
    out << m.left_prev.x() << ' ' << m.left_prev.y() << ' ' << m.right_prev.x() << ' ' << m.right_prev.y() << ' '
        << m.left_curr.x() << ' ' << m.left_curr.y() << ' ' << m.right_curr.x() << ' ' << m.right_curr.y() << ' '
        << int(inlier[i]) << '\n';
  }
}

void write_pose(std::ostream& out, double stamp, const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  const Eigen::Vector3d t = T.translation();
  out << std::fixed << std::setprecision(6) << stamp << ' ' << t.x() << ' ' << t.y() << ' ' << t.z() << ' '
      << std::setprecision(9) << q.x() << ' ' << q.y() << ' ' << q.z() << ' ' << q.w() << '\n';
}

int run(const Options& o) {
  OdometryParams params;
  const auto known = setters();
  for (const std::string& kv : o.sets) {
    const auto eq = kv.find('=');
    const auto it = eq == std::string::npos ? known.end() : known.find(kv.substr(0, eq));
    if (it == known.end()) throw std::invalid_argument("--set " + kv + ": unknown key (or no '=')");
    it->second(params, kv.substr(eq + 1));
  }
  params.keep_matches = !o.dump.empty();
  StereoOdometry vo(read_camera(o.frames + "/camera.yaml"), params);
  std::ifstream list(o.frames + "/frames.txt");
  if (!list) throw std::invalid_argument("cannot read " + o.frames + "/frames.txt");
  std::ofstream traj(o.out), stats;
  if (!o.stats.empty()) stats.open(o.stats);
  int index = 0, lost = 0, frames = 0;
  double stamp = 0.0;
  while (list >> index >> stamp) {
    char name[32];
    std::snprintf(name, sizeof(name), "/%06d_", index);
    const cv::Mat left = cv::imread(o.frames + name + "left.png", cv::IMREAD_GRAYSCALE);
    const cv::Mat right = cv::imread(o.frames + name + "right.png", cv::IMREAD_GRAYSCALE);
    if (left.empty() || right.empty()) throw std::invalid_argument(o.frames + name + "{left,right}.png missing");
    const std::clock_t c0 = std::clock();
    const FrameResult r = vo.process(left, right, stamp);
    const double cpu_ms = 1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
    write_pose(traj, stamp, r.pose);
    if (!o.dump.empty() && (o.dump_frames.empty() || std::count(o.dump_frames.begin(), o.dump_frames.end(), index)))
      dump_matches(o.dump + name + "matches.txt", r);
    lost += r.lost ? 1 : 0;
    ++frames;
    if (stats.is_open())
      stats << index << ' ' << std::fixed << std::setprecision(6) << stamp << ' ' << r.lost << ' ' << r.features_left
            << ' ' << r.matches << ' ' << r.inliers << ' ' << std::setprecision(3) << r.rms_px << ' ' << r.ms << ' ' << cpu_ms << ' ' << r.wide_retry << '\n';
  }
  std::cerr << "satloc_vo_replay: " << frames << " pairs, " << lost << " lost -> " << o.out << '\n';
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parse(argc, argv));
  } catch (const std::exception& e) {
    std::cerr << "satloc_vo_replay: error: " << e.what() << '\n';
    return 2;
  }
}
