// satloc_bench_pf: the time of one particle filter frame (predict, VO and road factors,
// sparse chamfer, ESS / resampling, ancestry, mode tracking) on a realistic synthetic map,
// 2 km x 2 km at 0.25 m per pixel (8000 x 8000), with a top view of about 2000 feature
// cells. Writes the pf.json of DESIGN §9.
//
//   satloc_bench_pf [--out pf.json] [--runs N] [--frames N] [--particles N] [--particles-global N]
//                   [--global-seeds N]
//
// Tracking: `--particles` (2000) from a known start, timed over `--frames` frames of a drive.
// Global: `--particles-global` (50000) from a uniform start over the road mask, in the
// global-localization setting (globalParams) but with KLD off so the count stays, timed
// over the same frames. Each figure is the median over all frames of
// all runs. Threads: OpenCV's parallel_for_ pool (cv::getNumThreads()). Besides, global
// localization runs on `--global-seeds` small synthetic worlds and reports how many converge.
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core/utility.hpp>

#include "satloc/pf/localizer.h"
#include "satloc/pf/synthetic.h"

using namespace satloc::pf;

namespace {

struct Options {
  std::string out = "pf.json";
  int runs = 3, frames = 30, global_seeds = 8;
  std::size_t particles = 2000, particles_global = 50000;
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "satloc_bench_pf: " << a << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--out") o.out = value();
    else if (a == "--runs") o.runs = std::stoi(value());
    else if (a == "--frames") o.frames = std::stoi(value());
    else if (a == "--particles") o.particles = std::stoul(value());
    else if (a == "--particles-global") o.particles_global = std::stoul(value());
    else if (a == "--global-seeds") o.global_seeds = std::stoi(value());
    else {
      std::cerr << "usage: satloc_bench_pf [--out pf.json] [--runs N] [--frames N] [--particles N]"
                   " [--particles-global N] [--global-seeds N]\n";
      std::exit(2);
    }
  }
  if (o.runs < 1 || o.frames < 1 || o.particles < 1 || o.particles_global < 1 || o.global_seeds < 1) {
    std::cerr << "satloc_bench_pf: --runs, --frames, --global-seeds and the particle counts must be >= 1\n";
    std::exit(2);
  }
  return o;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct Scene {
  SyntheticWorld world;
  std::shared_ptr<const PfMap> map;
  std::vector<Pose2> truth;
  std::vector<std::vector<Eigen::Vector2f>> top_views;
  std::vector<OdometryStep> steps;
};

Scene makeScene(int frames) {
  Scene s;
  SyntheticWorldParams wp;
  wp.width_m = wp.height_m = 2000.0;
  wp.roads_x = wp.roads_y = 10;
  wp.patches_per_100m = 120.0;
  s.world = makeSyntheticWorld(wp);
  s.map = std::make_shared<const PfMap>(buildPfMap(s.world.grid, s.world.road, s.world.features,
                                                   satloc::maps::LayerParams{}));
  s.truth = syntheticPoses(lDrive(s.world));
  // A wide multi-frame top view of about 2000 feature cells: those of the map in view plus
  // as many spurious ones again and a half (shadows, cars), placed at random.
  TopViewParams tv;
  tv.ahead_max_m = 45.0;
  tv.half_width_m = 20.0;
  tv.keep = 1.0;
  tv.outliers = 1.5;
  std::mt19937_64 rng(1);
  for (int k = 1; k <= frames && k < static_cast<int>(s.truth.size()); ++k) {
    s.top_views.push_back(syntheticTopView(s.world, s.truth[k], tv, rng));
    s.steps.push_back(syntheticStep(s.truth[k - 1], s.truth[k], 0.1, 0.02, 0.003, 0.002, rng));
  }
  return s;
}

// The global-localization setting that the gtest and the sweep below validate: KLD on,
// 200 chamfer points per particle (half the tracking default: 50k particles).
LocalizerParams globalParams() {
  LocalizerParams lp;
  lp.pf.resample.kld = true;
  lp.pf.resample.min_particles = 500;
  lp.pf.resample.max_particles = 50000;
  lp.pf.weight.max_chamfer_points = 200;
  return lp;
}

double cpuMs() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return 1e3 * static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_nsec);
}

double loadAverage() {
  std::ifstream in("/proc/loadavg");
  double load = -1.0;
  in >> load;
  return load;
}

struct Times {
  std::vector<double> wall_ms, cpu_ms;  ///< per frame; cpu_ms sums all threads
};

// The time of Localizer::update for each frame of one run.
void timeRun(Times* times, const Scene& s, bool global, std::size_t count, uint64_t seed) {
  LocalizerParams lp = global ? globalParams() : LocalizerParams{};
  lp.pf.resample.kld = false;  // the count stays at `count` while timed
  lp.pf.seed = seed;
  Localizer loc(lp);
  loc.setMap(s.map);
  if (global) {
    loc.initGlobal(0.0, 10.0, count);
  } else {
    loc.initKnown(0.0, s.truth[0], Eigen::Vector3d(25.0, 25.0, 0.0076).asDiagonal(), 10.0, count);
  }
  for (std::size_t k = 0; k < s.steps.size(); ++k) {
    FrameInput in;
    in.stamp = 0.1 * (k + 1);
    in.step = s.steps[k];
    in.top_view = s.top_views[k];
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = cpuMs();
    loc.update(in);
    times->cpu_ms.push_back(cpuMs() - c0);
    times->wall_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
}

// Global localization on small synthetic worlds (200 m x 200 m, seeds 1..n): how many
// converge (online error below 5 m for good) and after how long, as the gtest's setting.
struct GlobalSweep {
  int seeds = 0, converged = 0;
  double converged_after_s_median = -1.0, final_err_m_median = -1.0;
};

GlobalSweep globalSweep(int seeds) {
  const LocalizerParams lp = globalParams();
  GlobalSweep g;
  g.seeds = seeds;
  std::vector<double> after, final_err;
  for (int seed = 1; seed <= seeds; ++seed) {
    SyntheticWorldParams wp;
    wp.seed = static_cast<uint64_t>(seed);
    const SyntheticRun r = runSyntheticDrive(wp, lp, true, 50000);
    final_err.push_back(r.online_err_m.back());
    if (r.converged_after_frames < r.online_err_m.size()) {
      ++g.converged;
      after.push_back(0.1 * static_cast<double>(r.converged_after_frames));
    }
  }
  if (!after.empty()) g.converged_after_s_median = median(after);
  g.final_err_m_median = median(final_err);
  return g;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  const auto t0 = std::chrono::steady_clock::now();
  const Scene scene = makeScene(o.frames);
  const double scene_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::size_t cells = 0;
  for (const auto& tv : scene.top_views) cells += tv.size();
  Times track, global;
  const double load_before = loadAverage();
  for (int r = 0; r < o.runs; ++r) {
    timeRun(&track, scene, false, o.particles, 1 + r);
    timeRun(&global, scene, true, o.particles_global, 1 + r);
  }
  const GlobalSweep sweep = globalSweep(o.global_seeds);
  std::ostringstream j;
  j.setf(std::ios::fixed);
  j.precision(3);
  // cpu_ms: process CPU time per frame, summed over the threads; on a machine shared with
  // other work the wall time exceeds what the same 2 cores give when idle (about cpu_ms / 2).
  j << "{\"ms_median_2000\": " << median(track.wall_ms) << ", \"ms_median_global\": " << median(global.wall_ms)
    << ", \"particles_global\": " << o.particles_global << ", \"details\": {\"particles_tracking\": " << o.particles
    << ", \"map_px\": [" << scene.world.grid.width << ", " << scene.world.grid.height << "]"
    << ", \"top_view_cells_mean\": " << static_cast<double>(cells) / scene.top_views.size()
    << ", \"chamfer_points_tracking\": " << PfParams{}.weight.max_chamfer_points
    << ", \"chamfer_points_global\": " << globalParams().pf.weight.max_chamfer_points << ", \"frames\": " << scene.steps.size()
    << ", \"runs\": " << o.runs << ", \"threads\": " << cv::getNumThreads() << ", \"parallel\": \"cv::parallel_for_\""
    << ", \"cpu_ms_median_2000\": " << median(track.cpu_ms) << ", \"cpu_ms_median_global\": " << median(global.cpu_ms)
    << ", \"loadavg_1min\": [" << load_before << ", " << loadAverage() << "]"
    << ", \"scene_build_s\": " << scene_s << ", \"global_synthetic_200m\": {\"seeds\": " << sweep.seeds
    << ", \"converged\": " << sweep.converged << ", \"converged_after_s_median\": " << sweep.converged_after_s_median
    << ", \"final_err_m_median\": " << sweep.final_err_m_median << "}}}\n";
  std::ofstream out(o.out);
  if (!out) {
    std::cerr << "satloc_bench_pf: cannot write " << o.out << "\n";
    return 1;
  }
  out << j.str();
  std::cout << j.str();
  return out ? 0 : 1;
}
