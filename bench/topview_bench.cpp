// satloc_bench_topview: the top views of a run of simulator frames, for bench/topview.sh.
//
//   satloc_bench_topview --frames DIR [--config topview_builder.yaml] [--features features.yaml]
//                        [--repeat N]
//
// DIR (bench/topview_sim_frames.py) holds camera.yaml (fx, fy, cx, cy, baseline_m,
// base_T_left: 16 numbers row-major), poses.txt (per frame: index and the 16 numbers of
// base_link in map, row-major) and NNNN_left.png / NNNN_right.png. Each pair goes through
// MR-SGBM (the stereo_depth defaults) to its point cloud, then through the top-view core as
// topview_builder runs it (frame cells, K-frame accumulation with the poses, features): that
// part alone is timed. The flat-ground homography view of the left image is accumulated the
// same way, as the baseline, and the point-cloud view once more with the poses of the visual
// odometry core instead of the true ones. Written to DIR/views/: NNNN_{pc,hg,vo}_grey.png and
// NNNN_{pc,hg,vo}_known.png (row 0 = the grid's largest y), and DIR/views/times.txt (per frame: the
// index, ms of the point-cloud top view in all, then of its frame cells, accumulated view and
// features, and the cloud's point count; each the median of --repeat runs, default 5).
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "satloc/odometry/stereo_odometry.h"
#include "satloc/stereo/mr_sgbm.h"
#include "satloc/stereo/point_cloud.h"
#include "satloc/topview/homography.h"
#include "satloc/topview/top_view.h"

namespace fs = std::filesystem;
using namespace satloc;

namespace {

Eigen::Isometry3d isometry(const std::vector<double>& v) {
  if (v.size() != 16) throw std::runtime_error("a pose needs 16 numbers");
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = v[i];
  return Eigen::Isometry3d(m);
}

struct Frames {
  stereo::StereoModel camera;
  Eigen::Isometry3d base_T_left;
  std::vector<int> index;
  std::vector<Eigen::Isometry3d> map_T_base;
};

Frames readFrames(const fs::path& dir) {
  Frames f;
  const YAML::Node cam = YAML::LoadFile((dir / "camera.yaml").string());
  f.camera.fx = cam["fx"].as<double>();
  f.camera.fy = cam["fy"].as<double>();
  f.camera.cx = cam["cx"].as<double>();
  f.camera.cy = cam["cy"].as<double>();
  f.camera.baseline = cam["baseline_m"].as<double>();
  f.base_T_left = isometry(cam["base_T_left"].as<std::vector<double>>());
  std::ifstream poses(dir / "poses.txt");
  if (!poses) throw std::runtime_error("no " + (dir / "poses.txt").string());
  std::string line;
  while (std::getline(poses, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    int k;
    std::vector<double> v(16);
    s >> k;
    for (double& x : v) s >> x;
    if (!s) throw std::runtime_error("bad line in poses.txt: " + line);
    f.index.push_back(k);
    f.map_T_base.push_back(isometry(v));
  }
  return f;
}

/// The homography view's known cells as frame cells on the ground plane (z = 0), so that
/// the baseline is accumulated by the same code as the point-cloud view.
topview::FrameCells cellsOfView(const topview::TopView& view) {
  topview::FrameCells cells;
  for (int r = 0; r < view.grid.height; ++r)
    for (int c = 0; c < view.grid.width; ++c) {
      if (!view.known.at<uint8_t>(r, c)) continue;
      const Eigen::Vector2d xy = view.grid.pixelToMap(Eigen::Vector2d(c, r));
      cells.xyz.emplace_back(static_cast<float>(xy.x()), static_cast<float>(xy.y()), 0.0f);
      const cv::Vec3b& bgr = view.bgr.at<cv::Vec3b>(r, c);
      cells.bgr.emplace_back(bgr[0], bgr[1], bgr[2]);
    }
  return cells;
}

void readParams(const std::string& config, const std::string& features, topview::TopViewParams* t,
                maps::FeatureParams* fp) {
  if (!config.empty()) {
    const YAML::Node y = YAML::LoadFile(config);
    auto get = [&](const char* key, auto* value) {
      if (y[key]) *value = y[key].as<std::remove_pointer_t<decltype(value)>>();
    };
    get("resolution", &t->resolution);
    get("forward_m", &t->forward_m);
    get("behind_m", &t->behind_m);
    get("lateral_m", &t->lateral_m);
    get("max_range_m", &t->max_range_m);
    get("max_width_m", &t->max_width_m);
    get("above_camera_margin_m", &t->above_camera_margin_m);
    get("min_points", &t->min_points);
    get("lowest_z", &t->lowest_z);
    get("frames", &t->frames);
    get("decay", &t->decay);
  }
  if (!features.empty()) {
    const YAML::Node y = YAML::LoadFile(features);
    if (y["mode"]) {
      const std::string mode = y["mode"].as<std::string>();
      if (mode != "global" && mode != "tophat") throw std::runtime_error(features + ": mode must be global or tophat");
      fp->mode = mode == "global" ? maps::FeatureParams::Mode::kGlobal : maps::FeatureParams::Mode::kTopHat;
    }
    if (y["global_threshold"]) fp->global_threshold = y["global_threshold"].as<double>();
    if (y["tophat_radius_m"]) fp->tophat_radius_m = y["tophat_radius_m"].as<double>();
    if (y["tophat_threshold"]) fp->tophat_threshold = y["tophat_threshold"].as<double>();
    if (y["dark_features"]) fp->dark_features = y["dark_features"].as<bool>();
    if (y["min_area_m2"]) fp->min_area_m2 = y["min_area_m2"].as<double>();
  }
}

/// Adds frame i's cloud to `views` and returns the featured view, as topview_builder does per
/// cloud (message conversion aside). The work is timed `repeat` times, each from a copy of the
/// accumulator as it was, and the per-stage medians are written to `times`.
topview::TopView timedView(const stereo::PointCloud& cloud, const Frames& frames, size_t i,
                           const maps::FeatureParams& feature_params, int repeat,
                           topview::TopViewAccumulator* views, std::ostream& times) {
  using Clock = std::chrono::steady_clock;
  const auto ms = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
  };
  std::vector<std::vector<double>> stages(4);
  topview::TopView view;
  topview::TopViewAccumulator result = *views;
  for (int run = 0; run < repeat; ++run) {
    topview::TopViewAccumulator acc = *views;
    const auto t0 = Clock::now();
    topview::FrameCells cells = topview::frameCells(cloud, frames.base_T_left, acc.params());
    const auto t1 = Clock::now();
    acc.add(std::move(cells), frames.map_T_base[i]);
    view = acc.view();
    const auto t2 = Clock::now();
    topview::computeFeatures(&view, feature_params);
    const auto t3 = Clock::now();
    stages[0].push_back(ms(t0, t3));
    stages[1].push_back(ms(t0, t1));
    stages[2].push_back(ms(t1, t2));
    stages[3].push_back(ms(t2, t3));
    result = std::move(acc);
  }
  *views = std::move(result);
  times << frames.index[i];
  for (auto& v : stages) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    times << " " << v[v.size() / 2];
  }
  times << " " << cloud.size() << "\n";
  return view;
}

void writeView(const fs::path& out, int k, const char* kind, const topview::TopView& view) {
  char name[64];
  std::snprintf(name, sizeof(name), "%04d_%s_grey.png", k, kind);
  cv::imwrite((out / name).string(), view.grey);
  std::snprintf(name, sizeof(name), "%04d_%s_known.png", k, kind);
  cv::imwrite((out / name).string(), view.known);
}

int run(const fs::path& dir, const std::string& config, const std::string& features, int repeat) {
  const Frames frames = readFrames(dir);
  topview::TopViewParams params;
  maps::FeatureParams feature_params;
  readParams(config, features, &params, &feature_params);
  const fs::path out = dir / "views";
  fs::create_directories(out);
  stereo::MrSgbm sgbm{stereo::StereoParams()};
  topview::TopViewAccumulator point_views(params), homography_views(params), vo_views(params);
  odometry::StereoCamera vo_camera;
  vo_camera.fx = frames.camera.fx;
  vo_camera.fy = frames.camera.fy;
  vo_camera.cx = frames.camera.cx;
  vo_camera.cy = frames.camera.cy;
  vo_camera.baseline = frames.camera.baseline;
  odometry::StereoOdometry vo(vo_camera);
  const Eigen::Isometry3d& B = frames.base_T_left;
  std::ofstream times(out / "times.txt");
  for (size_t i = 0; i < frames.index.size(); ++i) {
    char name[64];
    std::snprintf(name, sizeof(name), "%04d", frames.index[i]);
    const cv::Mat left = cv::imread((dir / (std::string(name) + "_left.png")).string(), cv::IMREAD_COLOR);
    const cv::Mat right = cv::imread((dir / (std::string(name) + "_right.png")).string(), cv::IMREAD_COLOR);
    if (left.empty() || right.empty()) throw std::runtime_error(std::string("missing images of frame ") + name);
    const stereo::PointCloud cloud = stereo::reprojectToCloud(sgbm.compute(left, right), left, frames.camera);
    // Timed: what topview_builder does per cloud (message conversion aside).
    topview::TopView view = timedView(cloud, frames, i, feature_params, repeat, &point_views, times);
    writeView(out, frames.index[i], "pc", view);
    homography_views.add(cellsOfView(topview::homographyTopView(left, frames.camera, frames.base_T_left, params)),
                         frames.map_T_base[i]);
    writeView(out, frames.index[i], "hg", homography_views.view());
    // The same clouds accumulated with the visual odometry's poses, as topview_builder gets
    // them from visual_odometry (odom is base_link at the first frame; the frames are 0.1 s apart).
    cv::Mat left_grey, right_grey;
    cv::cvtColor(left, left_grey, cv::COLOR_BGR2GRAY);
    cv::cvtColor(right, right_grey, cv::COLOR_BGR2GRAY);
    const odometry::FrameResult step = vo.process(left_grey, right_grey, 0.1 * frames.index[i]);
    vo_views.add(topview::frameCells(cloud, frames.base_T_left, params), B * step.pose * B.inverse());
    writeView(out, frames.index[i], "vo", vo_views.view());
  }
  std::cout << "satloc_bench_topview: " << frames.index.size() << " frames -> " << out.string() << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string dir, config, features;
  int repeat = 5;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 < argc && a == "--frames") dir = argv[++i];
    else if (i + 1 < argc && a == "--config") config = argv[++i];
    else if (i + 1 < argc && a == "--features") features = argv[++i];
    else if (i + 1 < argc && a == "--repeat") repeat = std::max(1, std::atoi(argv[++i]));
    else {
      std::cerr << "usage: satloc_bench_topview --frames DIR [--config topview_builder.yaml] "
                   "[--features features.yaml] [--repeat N]\n";
      return 2;
    }
  }
  if (dir.empty()) {
    std::cerr << "satloc_bench_topview: --frames DIR is required\n";
    return 2;
  }
  try {
    return run(dir, config, features, repeat);
  } catch (const std::exception& e) {
    std::cerr << "satloc_bench_topview: error: " << e.what() << "\n";
    return 1;
  }
}
