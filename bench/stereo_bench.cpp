// satloc_bench_stereo: SGBM against MR-SGBM on the real Middlebury and KITTI pairs and, when
// given, on simulator frames with ground truth. Writes the `stereo` part of DESIGN §9 as JSON.
//
//   satloc_bench_stereo [--shared DIR] [--sim FRAMES_DIR]... [--runs N] [--out stereo.json]
//
// --timing-only measures only the 1024x768 frame. --sim may repeat (the demo and paper_2km frames, say): the figures pool all frames.
// FRAMES_DIR holds, per frame <id>: <id>.pfm (ground-truth disparity), <id>_left.png,
// <id>_right.png (the rectified pair) and optionally <id>_label.png (road where the label
// equals --road-label); bench/stereo_sim_frames.py extracts it from a simulated DATASET.
#include <algorithm>
#include <chrono>
#include <ctime>
#include <time.h>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "satloc/stereo/disparity_scores.h"
#include "satloc/stereo/ground_plane.h"
#include "satloc/stereo/mr_sgbm.h"
#include "satloc/stereo/point_cloud.h"

namespace fs = std::filesystem;
using namespace satloc::stereo;

namespace {

struct Options {
  std::string shared, out;
  std::vector<std::string> sim;
  int runs = 5;
  int road_label = 1;
  bool timing_only = false;
};

// A JSON object with fixed keys; numbers printed with 3 decimals, a missing one as null.
class Json {
 public:
  Json& num(const std::string& key, double v, bool valid = true) {
    std::ostringstream s;
    s.setf(std::ios::fixed);
    s.precision(3);
    if (valid) s << v; else s << "null";
    return raw(key, s.str());
  }
  Json& str(const std::string& key, const std::string& v) { return raw(key, "\"" + v + "\""); }
  Json& obj(const std::string& key, const Json& v) { return raw(key, v.text()); }
  std::string text() const {
    std::string t = "{";
    for (size_t i = 0; i < items_.size(); ++i) t += (i ? ", " : "") + items_[i];
    return t + "}";
  }

 private:
  Json& raw(const std::string& key, const std::string& v) {
    items_.push_back("\"" + key + "\": " + v);
    return *this;
  }
  std::vector<std::string> items_;
};

[[noreturn]] void die(const std::string& msg) {
  std::cerr << "satloc_bench_stereo: error: " << msg << "\n";
  std::exit(2);
}

cv::Mat readImage(const fs::path& p, int flags) {
  cv::Mat m = cv::imread(p.string(), flags);
  if (m.empty()) die("cannot read " + p.string());
  return m;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// Runs the matcher `runs` times on one pair, after one untimed warm-up run (buffers, thread
// pool) if runs > 1; returns the last disparity and the median ms.
// The process CPU time (all threads) of each run goes to *cpu_ms if given: on a machine
// that others load, it shows the work itself, which the wall time then only bounds.
cv::Mat timed(MrSgbm& m, const cv::Mat& l, const cv::Mat& r, int runs, double* ms,
              double* cpu_ms = nullptr) {
  std::vector<double> t, cpu;
  cv::Mat d;
  if (runs > 1) m.compute(l, r);
  for (int i = 0; i < runs; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    d = m.compute(l, r);
    cpu.push_back(1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  *ms = median(t);
  if (cpu_ms) *cpu_ms = median(cpu);
  return d;
}

// The matchers compared. "sgbm" is single-level OpenCV SGBM as usually run (its left band of
// num_disparities columns stays empty); "sgbm_padded" adds MR-SGBM's left-border padding, so
// that "mr_sgbm" against it shows what the pyramid alone adds.
struct Variant {
  const char* name;
  int levels;
  bool fill_left_border;
  SgbmMode mode;
};
const Variant kVariants[] = {{"sgbm", 1, false, SgbmMode::kThreeWay},
                             {"sgbm_padded", 1, true, SgbmMode::kThreeWay},
                             {"mr_sgbm", 4, true, SgbmMode::kThreeWay},
                             {"tsgm", 4, true, SgbmMode::kBounded}};

StereoParams variantParams(StereoParams p, const Variant& v) {
  p.levels = v.levels;
  p.fill_left_border = v.fill_left_border;
  p.mode = v.mode;
  return p;
}

Json scoresJson(const DisparityScores& s, double road_density, bool has_road, double ms) {
  return Json()
      .num("density_pct", s.density_pct)
      .num("density_road_pct", road_density, has_road)
      .num("bad3_pct", s.bad3_pct)
      .num("mae_px", s.mae_px)
      .num("ms_median", ms);
}

// Middlebury Aloe at full size: its ground truth is for the full-size pair (max 211 px).
Json benchMiddlebury(const fs::path& dir, int runs) {
  const cv::Mat l = readImage(dir / "aloeL.jpg", cv::IMREAD_GRAYSCALE);
  const cv::Mat r = readImage(dir / "aloeR.jpg", cv::IMREAD_GRAYSCALE);
  const cv::Mat gt = readImage(dir / "aloeGT.png", cv::IMREAD_GRAYSCALE);
  StereoParams p;
  p.num_disparities = 224;
  p.fine_disparities = 0;  // not a road scene: the full-resolution level searches it all
  p.fine_bottom_fraction = 1.0;  // ... and matches every row
  p.roi_top_fraction = 0.0;
  Json out;
  for (const Variant& v : kVariants) {
    MrSgbm m(variantParams(p, v));
    double ms = 0;
    const cv::Mat d = timed(m, l, r, runs, &ms);
    const DisparityScores s = scoreDisparity(d, gt);
    out.obj(v.name, scoresJson(s, 0, false, ms));
    std::cerr << "middlebury_aloe " << v.name << " density "
              << s.density_pct << " % bad3 " << s.bad3_pct << " % mae " << s.mae_px << " px, "
              << ms << " ms\n";
  }
  return out;
}

// KITTI 06 frame 12: no ground truth, so the plausibility of the ground plane 5-20 m ahead.
struct KittiPlane {
  double density_pct = 0, height_m = 0, tilt_deg = 0, ms = 0;
  bool found = false;
  cv::Range rows;
};

StereoModel kittiModel(const fs::path& dir) {
  YAML::Node calib;
  try {
    calib = YAML::LoadFile((dir / "KITTI04-12.yaml").string());
  } catch (const YAML::Exception& e) {
    die("cannot read " + (dir / "KITTI04-12.yaml").string() + ": " + e.what());
  }
  StereoModel model;
  try {
    model.fx = calib["Camera.fx"].as<double>();
    model.fy = calib["Camera.fy"].as<double>();
    model.cx = calib["Camera.cx"].as<double>();
    model.cy = calib["Camera.cy"].as<double>();
    model.baseline = calib["Camera.bf"].as<double>() / model.fx;
  } catch (const YAML::Exception& e) {
    die("KITTI04-12.yaml lacks Camera.fx/fy/cx/cy/bf: " + std::string(e.what()));
  }
  return model;
}

// The ground plane of the KITTI pair matched with `p` (its matcher and threads), with
// KITTI's range: the 0.54 m baseline puts the road 5 m ahead at 76 px.
KittiPlane kittiPlane(const fs::path& dir, StereoParams p, int runs) {
  const cv::Mat l = readImage(dir / "kitti06-12.png", cv::IMREAD_GRAYSCALE);
  const cv::Mat r = readImage(dir / "kitti06-12-R.png", cv::IMREAD_GRAYSCALE);
  const StereoModel model = kittiModel(dir);
  p.num_disparities = 128;
  p.fine_disparities = 0;  // the road itself needs the whole range at KITTI's baseline
  p.fine_bottom_fraction = 1.0;  // and its known answers are for full-resolution rows
  MrSgbm m(p);
  KittiPlane k;
  const cv::Mat d = timed(m, l, r, runs, &k.ms);
  k.rows = m.roiRows(d.rows);
  k.density_pct = 100.0 * disparityDensity(d.rowRange(k.rows).clone());
  const GroundPlane g = fitGroundPlane(reprojectToCloud(d, l, model).xyz);
  k.found = g.inliers > 0;
  k.height_m = g.cameraHeight();
  k.tilt_deg = g.tiltDeg();
  return k;
}

Json benchKitti(const fs::path& dir, int runs) {
  const KittiPlane k = kittiPlane(dir, StereoParams(), runs);
  std::cerr << "kitti06 mr_sgbm density " << k.density_pct << " % (ROI rows " << k.rows.start << "-" << k.rows.end
            << "), ground " << k.height_m << " m below, tilt " << k.tilt_deg << " deg, " << k.ms << " ms\n";
  return Json()
      .num("density_pct", k.density_pct)
      .num("ground_height_m", k.height_m, k.found)
      .num("ground_tilt_deg", k.tilt_deg, k.found)
      .num("ms_median", k.ms);
}

// The 1024x768 timing of the issue: the Middlebury pair resized to 1024x768 (rows and columns
// scale independently, which keeps the pair rectified), default parameters and ROI.
Json benchTiming(const fs::path& dir, int runs) {
  cv::Mat l = readImage(dir / "aloeL.jpg", cv::IMREAD_GRAYSCALE);
  cv::Mat r = readImage(dir / "aloeR.jpg", cv::IMREAD_GRAYSCALE);
  cv::resize(l, l, cv::Size(1024, 768), 0, 0, cv::INTER_AREA);
  cv::resize(r, r, cv::Size(1024, 768), 0, 0, cv::INTER_AREA);
  Json out;
  out.str("source", "middlebury_aloe resized to 1024x768");
  for (double top : {StereoParams().roi_top_fraction, 0.0}) {
    for (const Variant& v : kVariants) {
      StereoParams p = variantParams(StereoParams(), v);
      p.roi_top_fraction = top;
      MrSgbm m(p);
      double ms = 0, cpu_ms = 0;
      timed(m, l, r, std::max(runs, 5), &ms, &cpu_ms);
      const std::string name = std::string(v.name) + (top > 0.0 ? "" : "_full_frame");
      out.num(name + "_ms_median", ms).num(name + "_cpu_ms_median", cpu_ms);
      std::cerr << "1024x768 " << (top > 0.0 ? "default ROI " : "full frame  ")
                << v.name << " " << ms << " ms (CPU " << cpu_ms << " ms)\n";
    }
  }
  return out;
}

// The ground-truth disparities (*.pfm) of the simulator frame folders, sorted per folder.
std::vector<fs::path> simFrames(const std::vector<std::string>& dirs) {
  std::vector<fs::path> pfms;
  for (const auto& dir : dirs) {
    std::vector<fs::path> found;
    if (!fs::is_directory(dir)) die("--sim " + dir + " is not a folder");
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".pfm") found.push_back(e.path());
    if (found.empty()) die("no *.pfm ground-truth disparity in " + dir);
    std::sort(found.begin(), found.end());
    pfms.insert(pfms.end(), found.begin(), found.end());
  }
  return pfms;
}

// Simulator frames: the medians over the frames of each figure, default (BumbleBee2) params.
Json benchSim(const std::vector<std::string>& dirs, int road_label) {
  const std::vector<fs::path> pfms = simFrames(dirs);
  Json out;
  for (const Variant& v : kVariants) {
    MrSgbm m(variantParams(StereoParams(), v));
    std::map<std::string, std::vector<double>> f;
    bool has_road = false;
    for (const auto& pfm : pfms) {
      const std::string stem = (pfm.parent_path() / pfm.stem()).string();
      const cv::Mat gt = readImage(pfm, cv::IMREAD_UNCHANGED);
      const cv::Mat l = readImage(stem + "_left.png", cv::IMREAD_GRAYSCALE);
      const cv::Mat r = readImage(stem + "_right.png", cv::IMREAD_GRAYSCALE);
      if (gt.type() != CV_32FC1 || gt.size() != l.size())
        die(pfm.string() + " is not a 1-channel float PFM of the left image's size");
      double ms = 0;
      const cv::Mat d = timed(m, l, r, 1, &ms);
      const DisparityScores s = scoreDisparity(d, gt);
      f["density_pct"].push_back(s.density_pct);
      f["bad3_pct"].push_back(s.bad3_pct);
      f["mae_px"].push_back(s.mae_px);
      f["ms_median"].push_back(ms);
      if (fs::exists(stem + "_label.png")) {
        const cv::Mat road = readImage(stem + "_label.png", cv::IMREAD_GRAYSCALE) == road_label;
        const DisparityScores sr = scoreDisparity(d, gt, road);
        if (sr.ground_truth_pixels > 0) {
          f["density_road_pct"].push_back(sr.density_pct);
          has_road = true;
        }
      }
    }
    DisparityScores s;
    s.density_pct = median(f["density_pct"]);
    s.bad3_pct = median(f["bad3_pct"]);
    s.mae_px = median(f["mae_px"]);
    const double road = median(f["density_road_pct"]);
    out.obj(v.name, scoresJson(s, road, has_road, median(f["ms_median"])));
    std::cerr << "sim (" << pfms.size() << " frames) " << v.name
              << " density " << s.density_pct << " % road " << road << " % bad3 " << s.bad3_pct
              << " % mae " << s.mae_px << " px, " << median(f["ms_median"]) << " ms\n";
  }
  return out;
}

// Issue 27's table, in one run on the same frames: the coarse-to-fine SGM with bounded
// intervals (tsgm, "new"), MR-SGBM as configured by default ("mr_sgbm") and OpenCV's
// StereoSGBM 3-way over the full frame with the same disparity range ("sgbm3way_full").
// CPU ms: one thread (as stereo_depth runs), the process's CPU time; wall ms: the default
// threads. Sim figures are medians over the frames, bad3 on the road; Middlebury Aloe and the
// KITTI 06 ground plane as in their own sections, per matcher (KITTI over MR-SGBM's region of
// interest for all three: the plane is fitted to the road rows).
struct SideBySide {
  const char* name;
  StereoParams params;
};

std::vector<SideBySide> sideBySideMatchers() {
  StereoParams tsgm, full;
  tsgm.mode = SgbmMode::kBounded;
  full.levels = 1;
  full.roi_top_fraction = 0.0;
  full.fill_left_border = false;
  return {{"new", tsgm}, {"mr_sgbm", StereoParams()}, {"sgbm3way_full", full}};
}

// CPU ms of the calling thread (the matchers run with threads 1 here): the idle wait of
// another matcher's thread pool is not counted, as the process's CPU time would.
double threadCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e3 * static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_nsec);
}

Json sideBySide(const std::vector<std::string>& dirs, const fs::path& shared, int road_label) {
  const std::vector<fs::path> pfms = simFrames(dirs);
  const std::vector<SideBySide> matchers = sideBySideMatchers();
  std::vector<std::unique_ptr<MrSgbm>> serial, parallel;
  for (const SideBySide& m : matchers) {
    StereoParams one = m.params;
    one.threads = 1;
    serial.push_back(std::make_unique<MrSgbm>(one));
    parallel.push_back(std::make_unique<MrSgbm>(m.params));
  }
  // Frame by frame, each matcher in turn (the load of a shared machine drifts: in turn, it
  // weighs on all three alike); per frame the median of 3 runs after a warm-up.
  std::vector<std::map<std::string, std::vector<double>>> f(matchers.size());
  for (const auto& pfm : pfms) {
    const std::string stem = (pfm.parent_path() / pfm.stem()).string();
    const cv::Mat gt = readImage(pfm, cv::IMREAD_UNCHANGED);
    const cv::Mat l = readImage(stem + "_left.png", cv::IMREAD_GRAYSCALE);
    const cv::Mat r = readImage(stem + "_right.png", cv::IMREAD_GRAYSCALE);
    const bool labelled = fs::exists(stem + "_label.png");
    const cv::Mat road = labelled ? readImage(stem + "_label.png", cv::IMREAD_GRAYSCALE) == road_label : cv::Mat();
    // Every pixel of stereo_depth's region of interest (road, scenery and cars): all of them
    // go into the cloud, not only the road's.
    const StereoParams defaults;
    cv::Mat roi(l.size(), CV_8UC1, cv::Scalar(0));
    roi.rowRange(static_cast<int>(defaults.roi_top_fraction * l.rows),
                 static_cast<int>(defaults.roi_bottom_fraction * l.rows))
        .setTo(255);
    for (size_t i = 0; i < matchers.size(); ++i) {
      cv::Mat d = serial[i]->compute(l, r);
      std::vector<double> cpu;
      for (int k = 0; k < 3; ++k) {
        const double c0 = threadCpuMs();
        d = serial[i]->compute(l, r);
        cpu.push_back(threadCpuMs() - c0);
      }
      double wall = 0;
      timed(*parallel[i], l, r, 3, &wall);
      f[i]["cpu_ms"].push_back(median(cpu));
      f[i]["wall_ms"].push_back(wall);
      const DisparityScores sa = scoreDisparity(d, gt, roi);
      if (sa.ground_truth_pixels > 0) {
        f[i]["roi_density_pct"].push_back(sa.density_pct);
        f[i]["roi_bad3_pct"].push_back(sa.bad3_pct);
      }
      if (!labelled) continue;
      const DisparityScores sr = scoreDisparity(d, gt, road);
      if (sr.ground_truth_pixels == 0) continue;
      f[i]["road_density_pct"].push_back(sr.density_pct);
      f[i]["bad3_pct"].push_back(sr.bad3_pct);
    }
  }
  const cv::Mat aloe_l = readImage(shared / "middlebury_aloe" / "aloeL.jpg", cv::IMREAD_GRAYSCALE);
  const cv::Mat aloe_r = readImage(shared / "middlebury_aloe" / "aloeR.jpg", cv::IMREAD_GRAYSCALE);
  const cv::Mat aloe_gt = readImage(shared / "middlebury_aloe" / "aloeGT.png", cv::IMREAD_GRAYSCALE);
  Json out;
  for (size_t i = 0; i < matchers.size(); ++i) {
    // Middlebury at its full size and range, every row, as benchMiddlebury() runs it.
    StereoParams p = serial[i]->params();
    p.num_disparities = 224;
    p.fine_disparities = 0;
    p.fine_bottom_fraction = 1.0;
    p.roi_top_fraction = 0.0;
    MrSgbm aloe(p);
    const DisparityScores sm = scoreDisparity(aloe.compute(aloe_l, aloe_r), aloe_gt);
    const KittiPlane k = kittiPlane(shared / "kitti06_stereo", serial[i]->params(), 1);
    auto& m = f[i];
    out.obj(matchers[i].name, Json()
                                  .num("cpu_ms", median(m["cpu_ms"]))
                                  .num("wall_ms", median(m["wall_ms"]))
                                  .num("road_density_pct", median(m["road_density_pct"]), !m["road_density_pct"].empty())
                                  .num("bad3_pct", median(m["bad3_pct"]), !m["bad3_pct"].empty())
                                  .num("roi_density_pct", median(m["roi_density_pct"]), !m["roi_density_pct"].empty())
                                  .num("roi_bad3_pct", median(m["roi_bad3_pct"]), !m["roi_bad3_pct"].empty())
                                  .num("middlebury_density_pct", sm.density_pct)
                                  .num("middlebury_bad3_pct", sm.bad3_pct)
                                  .num("kitti_ground_height_m", k.height_m, k.found)
                                  .num("kitti_ground_tilt_deg", k.tilt_deg, k.found));
    std::cerr << "side by side (" << pfms.size() << " frames) " << matchers[i].name << ": CPU "
              << median(m["cpu_ms"]) << " ms, wall " << median(m["wall_ms"]) << " ms, road density "
              << median(m["road_density_pct"]) << " %, road bad3 " << median(m["bad3_pct"])
              << " %, ROI density " << median(m["roi_density_pct"]) << " %, ROI bad3 " << median(m["roi_bad3_pct"])
              << " %; Middlebury density " << sm.density_pct << " %, bad3 " << sm.bad3_pct << " %; KITTI ground "
              << k.height_m << " m below, tilt " << k.tilt_deg << " deg\n";
  }
  out.num("speedup_vs_sgbm3way_full", median(f[2]["cpu_ms"]) / std::max(median(f[0]["cpu_ms"]), 1e-9));
  return out;
}

Options parse(int argc, char** argv) {
  Options o;
  const char* env = std::getenv("SATLOC_SHARED_DATA");
  o.shared = env ? env : "../shared/data";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) die("option " + a + " needs a value");
      return argv[++i];
    };
    if (a == "--shared") o.shared = value();
    else if (a == "--sim") o.sim.push_back(value());
    else if (a == "--out") o.out = value();
    else if (a == "--runs") o.runs = std::atoi(value().c_str());
    else if (a == "--road-label") o.road_label = std::atoi(value().c_str());
    else if (a == "--timing-only") o.timing_only = true;
    else if (a == "-h" || a == "--help") {
      std::cout << "usage: satloc_bench_stereo [--shared DIR] [--sim FRAMES_DIR]... [--runs N]"
                   " [--road-label V] [--timing-only] [--out stereo.json]\n";
      std::exit(0);
    } else {
      die("unknown option " + a);
    }
  }
  if (o.runs < 1) die("--runs must be >= 1");
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  try {
    Json result;
    if (!o.timing_only) {
      if (!o.sim.empty()) {
        result.obj("sim", benchSim(o.sim, o.road_label));
        result.obj("side_by_side", sideBySide(o.sim, fs::path(o.shared), o.road_label));
      }
      result.obj("middlebury_aloe", benchMiddlebury(fs::path(o.shared) / "middlebury_aloe", o.runs));
      result.obj("kitti06", benchKitti(fs::path(o.shared) / "kitti06_stereo", o.runs));
    }
    result.obj("timing_1024x768", benchTiming(fs::path(o.shared) / "middlebury_aloe", o.runs));
    const std::string text = result.text() + "\n";
    if (o.out.empty()) {
      std::cout << text;
    } else {
      std::ofstream f(o.out);
      if (!(f << text)) die("cannot write " + o.out);
    }
  } catch (const std::exception& e) {
    die(e.what());
  }
  return 0;
}
