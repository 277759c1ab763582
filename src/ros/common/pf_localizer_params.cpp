#include "satloc/ros/pf_localizer_params.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace satloc {
namespace {

/// pf::validate(params), its std::invalid_argument rethrown as the parameter's error.
template <typename T>
void validated(const T& params) {
  try {
    pf::validate(params);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(std::string("parameter ~") + e.what());
  }
}

void require(bool ok, const std::string& what) {
  if (!ok) throw std::runtime_error("parameter ~" + what);
}

void readCore(const ros::NodeHandle& pnh, pf::LocalizerParams* core) {
  pf::MotionParams& m = core->pf.motion;
  pnh.param("sigma_theta_rad", m.sigma_theta_rad, m.sigma_theta_rad);
  pnh.param("sigma_v_mps", m.sigma_v_mps, m.sigma_v_mps);
  pnh.param("nominal_dt_s", m.nominal_dt_s, m.nominal_dt_s);
  pnh.param("sigma_accel_unobserved", m.sigma_accel_unobserved, m.sigma_accel_unobserved);
  pnh.param("sigma_yaw_rate_unobserved", m.sigma_yaw_rate_unobserved, m.sigma_yaw_rate_unobserved);
  pnh.param("vo_gain", m.vo_gain, m.vo_gain);
  pnh.param("vo_gain_v", m.vo_gain_v, m.vo_gain_v);
  pnh.param("sigma_vo_scale", m.sigma_vo_scale, m.sigma_vo_scale);
  pnh.param("sigma_vo_scale_init", m.sigma_vo_scale_init, m.sigma_vo_scale_init);
  pnh.param("vo_scale_min", m.vo_scale_min, m.vo_scale_min);
  pnh.param("vo_scale_max", m.vo_scale_max, m.vo_scale_max);
  pf::WeightParams& w = core->pf.weight;
  pnh.param("vo_weight", w.vo_weight, w.vo_weight);
  pnh.param("s_theta", w.s_theta, w.s_theta);
  pnh.param("s_d", w.s_d, w.s_d);
  pnh.param("road_weight", w.road_weight, w.road_weight);
  pnh.param("chamfer_weight", w.chamfer_weight, w.chamfer_weight);
  pnh.param("s_I", w.s_I, w.s_I);
  pnh.param("max_chamfer_points", w.max_chamfer_points, w.max_chamfer_points);
  pnh.param("chamfer_background", w.chamfer_background, w.chamfer_background);
  pnh.param("gps_weight", w.gps_weight, w.gps_weight);
  pnh.param("outside_likelihood", w.outside_likelihood, w.outside_likelihood);
  pf::ResampleParams& r = core->pf.resample;
  pnh.param("ess_fraction", r.ess_fraction, r.ess_fraction);
  pnh.param("kld", r.kld, r.kld);
  pnh.param("kld_epsilon", r.kld_epsilon, r.kld_epsilon);
  pnh.param("kld_z", r.kld_z, r.kld_z);
  pnh.param("kld_cell_m", r.kld_cell_m, r.kld_cell_m);
  pnh.param("kld_cell_rad", r.kld_cell_rad, r.kld_cell_rad);
  pnh.param("min_particles", r.min_particles, r.min_particles);
  pnh.param("max_particles", r.max_particles, r.max_particles);
  pnh.param("alpha_slow", r.alpha_slow, r.alpha_slow);
  pnh.param("alpha_fast", r.alpha_fast, r.alpha_fast);
  pnh.param("recovery_min_share", r.recovery_min_share, r.recovery_min_share);
  pnh.param("road_heading_share", core->pf.road_heading_share, core->pf.road_heading_share);
  pnh.param("road_heading_sigma_rad", core->pf.road_heading_sigma_rad, core->pf.road_heading_sigma_rad);
  int seed = static_cast<int>(core->pf.seed);
  pnh.param("seed", seed, seed);
  require(seed >= 0, "seed must be >= 0");
  core->pf.seed = static_cast<uint64_t>(seed);
  pnh.param("threads_chunks", core->pf.threads_chunks, core->pf.threads_chunks);
  pnh.param("keep_ancestry", core->pf.keep_ancestry, core->pf.keep_ancestry);
  pnh.param("prune_every", core->pf.prune_every, core->pf.prune_every);
  pnh.param("global_s_I", core->global_s_I, core->global_s_I);
  pnh.param("global_chamfer_background", core->global_chamfer_background, core->global_chamfer_background);
  pnh.param("global_sigma_theta_rad", core->global_sigma_theta_rad, core->global_sigma_theta_rad);
  pnh.param("global_sigma_v_mps", core->global_sigma_v_mps, core->global_sigma_v_mps);
  pnh.param("global_until_sigma", core->global_until_sigma_m, core->global_until_sigma_m);
  pnh.param("global_kld", core->global_kld, core->global_kld);
  pnh.param("global_until_frames", core->global_until_frames, core->global_until_frames);
  require(core->global_until_frames >= 1, "global_until_frames must be >= 1");
  pnh.param("vo_scale_start_sigma", core->vo_scale_start_sigma_m, core->vo_scale_start_sigma_m);
  pnh.param("vo_scale_start_frames", core->vo_scale_start_frames, core->vo_scale_start_frames);
  require(core->vo_scale_start_sigma_m >= 0.0 && core->vo_scale_start_frames >= 1,
          "vo_scale_start_sigma must be >= 0 and vo_scale_start_frames >= 1");
  pnh.param("sigma_vo_scale_early", core->sigma_vo_scale_early, core->sigma_vo_scale_early);
  pnh.param("vo_scale_early_frames", core->vo_scale_early_frames, core->vo_scale_early_frames);
  require(core->sigma_vo_scale_early >= 0.0 && core->vo_scale_early_frames > 0.0,
          "sigma_vo_scale_early must be >= 0 and vo_scale_early_frames > 0");
  pnh.param("reacquire_vo_gain_v", core->reacquire_vo_gain_v, core->reacquire_vo_gain_v);
  pnh.param("reacquire_until_sigma", core->reacquire_until_sigma_m, core->reacquire_until_sigma_m);
  pnh.param("reacquire_frames", core->reacquire_frames, core->reacquire_frames);
  require(core->reacquire_vo_gain_v <= 1.0 && core->reacquire_until_sigma_m > 0.0 && core->reacquire_frames >= 1,
          "reacquire_vo_gain_v must be <= 1 (< 0: off), reacquire_until_sigma > 0 and reacquire_frames >= 1");
  pf::HypothesisParams& h = core->global_hypotheses;
  pnh.param("global_hypotheses", h.enabled, h.enabled);
  pnh.param("hypothesis_cell_m", h.cell_m, h.cell_m);
  pnh.param("hypothesis_cell_rad", h.cell_rad, h.cell_rad);
  pnh.param("hypothesis_min_particles", h.min_particles, h.min_particles);
  pnh.param("hypothesis_min_share", h.min_share, h.min_share);
  pnh.param("max_hypotheses", h.max_hypotheses, h.max_hypotheses);
  validated(h);
  require(core->global_s_I > 0.0 && core->global_sigma_theta_rad >= 0.0 && core->global_sigma_v_mps >= 0.0 && core->global_until_sigma_m > 0.0,
          "global_s_I and global_until_sigma must be > 0, global_sigma_theta_rad and global_sigma_v_mps >= 0");
  pf::ModeParams& md = core->modes;
  pnh.param("max_modes", md.max_modes, md.max_modes);
  pnh.param("mode_cell_m", md.cell_m, md.cell_m);
  pnh.param("mode_radius_m", md.radius_m, md.radius_m);
  pnh.param("mode_gate_m", md.gate_m, md.gate_m);
  pnh.param("switch_ratio", md.switch_ratio, md.switch_ratio);
  pnh.param("switch_frames", md.switch_frames, md.switch_frames);
  validated(core->pf);
  require(md.max_modes >= 1 && md.cell_m > 0.0 && md.radius_m > 0.0 && md.gate_m > 0.0,
          "max_modes must be >= 1 and mode_cell_m, mode_radius_m, mode_gate_m > 0");
}

void readGeoOrigin(const ros::NodeHandle& pnh, PfLocalizerParams* p) {
  geo::GeoPoint g;
  if (pnh.getParam("geo_origin_lat", g.lat) && pnh.getParam("geo_origin_lon", g.lon)) {
    pnh.param("geo_origin_alt", g.alt, 0.0);
    require(std::abs(g.lat) <= 90.0 && std::abs(g.lon) <= 180.0, "geo_origin_lat/lon out of range (degrees)");
    p->geo_origin = g;
    return;
  }
  std::string map;
  if (!pnh.getParam("map", map) || map.empty()) return;
  const std::string yaml = map.size() > 5 && map.substr(map.size() - 5) == ".yaml" ? map : map + "/map.yaml";
  try {
    const YAML::Node origin = YAML::LoadFile(yaml)["geo_origin"];
    if (!origin) throw std::runtime_error("no geo_origin");
    g.lat = origin["lat"].as<double>();
    g.lon = origin["lon"].as<double>();
    g.alt = origin["alt"] ? origin["alt"].as<double>() : 0.0;
  } catch (const std::exception& e) {
    throw std::runtime_error("parameter ~map: cannot read geo_origin {lat, lon} from " + yaml + ": " + e.what());
  }
  p->geo_origin = g;
}

}  // namespace

void readPfLocalizerParams(const ros::NodeHandle& pnh, PfLocalizerParams* p) {
  pnh.param("map_frame", p->map_frame, p->map_frame);
  pnh.param("odom_frame", p->odom_frame, p->odom_frame);
  pnh.param("base_frame", p->base_frame, p->base_frame);
  pnh.param("init_mode", p->init_mode, p->init_mode);
  require(p->init_mode == "known" || p->init_mode == "global", "init_mode must be 'known' or 'global'");
  std::vector<double> pose;
  if (pnh.getParam("init_pose", pose)) {
    require(pose.size() == 3, "init_pose must be [x, y, yaw] (m, m, rad)");
    p->init_pose = pf::Pose2{pose[0], pose[1], pose[2]};
  }
  pnh.param("init_sigma_xy", p->init_sigma_xy_m, p->init_sigma_xy_m);
  pnh.param("init_sigma_yaw", p->init_sigma_yaw_rad, p->init_sigma_yaw_rad);
  pnh.param("init_speed", p->init_speed_mps, p->init_speed_mps);
  require(p->init_sigma_xy_m > 0.0 && p->init_sigma_yaw_rad > 0.0, "init_sigma_xy and init_sigma_yaw must be > 0");
  pnh.param("particles_known", p->particles_known, p->particles_known);
  pnh.param("particles_global", p->particles_global, p->particles_global);
  require(p->particles_known > 0 && p->particles_global > 0, "particles_known and particles_global must be > 0");
  pnh.param("transform_tolerance", p->transform_tolerance_s, p->transform_tolerance_s);
  pnh.param("max_vo_gap", p->max_vo_gap_s, p->max_vo_gap_s);
  pnh.param("max_time_jump_back", p->max_time_jump_back_s, p->max_time_jump_back_s);
  require(p->max_time_jump_back_s > 0.0, "max_time_jump_back must be > 0 (s)");
  pnh.param("max_vo_speed", p->vo_limits.max_speed_mps, p->vo_limits.max_speed_mps);
  pnh.param("max_vo_yaw_rate", p->vo_limits.max_yaw_rate, p->vo_limits.max_yaw_rate);
  require(p->vo_limits.max_speed_mps > 0.0 && p->vo_limits.max_yaw_rate > 0.0,
          "max_vo_speed and max_vo_yaw_rate must be > 0");
  pnh.param("max_vo_step", p->vo_limits.max_step_s, p->vo_limits.max_step_s);
  require(p->vo_limits.max_step_s > 0.0, "max_vo_step must be > 0 (s)");
  pnh.param("features_timeout", p->features_timeout_s, p->features_timeout_s);
  pnh.param("stamp_tolerance", p->stamp_tolerance_s, p->stamp_tolerance_s);
  require(p->transform_tolerance_s >= 0.0 && p->max_vo_gap_s > 0.0 && p->features_timeout_s >= 0.0 &&
              p->stamp_tolerance_s >= 0.0,
          "transform_tolerance, features_timeout, stamp_tolerance must be >= 0 and max_vo_gap > 0 (s)");
  pnh.param("distance_max_m", p->distance_max_m, p->distance_max_m);
  pnh.param("road_floor", p->road_floor, p->road_floor);
  require(p->distance_max_m > 0.0, "distance_max_m must be > 0 (metres, as map_server's)");
  require(p->road_floor > 0.0 && p->road_floor <= 1.0, "road_floor must be in (0, 1]");
  pnh.param("gps_sigma", p->gps_sigma_m, p->gps_sigma_m);
  pnh.param("gps_max_age", p->gps_max_age_s, p->gps_max_age_s);
  require(p->gps_sigma_m > 0.0 && p->gps_max_age_s >= 0.0, "gps_sigma must be > 0 and gps_max_age >= 0");
  pnh.param("converged_sigma", p->converged_sigma_m, p->converged_sigma_m);
  pnh.param("max_published_particles", p->max_published_particles, p->max_published_particles);
  require(p->max_published_particles > 0, "max_published_particles must be > 0");
  pnh.param("publish_tf", p->publish_tf, p->publish_tf);
  pnh.param("path_max_poses", p->path_max_poses, p->path_max_poses);
  pnh.param("path_publish_rate", p->path_publish_rate_hz, p->path_publish_rate_hz);
  require(p->path_max_poses == 0 || p->path_max_poses >= 2, "path_max_poses must be 0 (no bound) or >= 2");
  require(p->path_publish_rate_hz >= 0.0, "path_publish_rate must be >= 0 (Hz; 0: every pose)");
  pnh.param("fix_altitude_sigma", p->fix_altitude_sigma_m, p->fix_altitude_sigma_m);
  require(p->fix_altitude_sigma_m > 0.0, "fix_altitude_sigma must be > 0 (m)");
  pnh.param("output_dir", p->output_dir, p->output_dir);
  pnh.param("lost_drop", p->lost.lost_drop, p->lost.lost_drop);
  pnh.param("lost_slow_rate", p->lost.slow_rate, p->lost.slow_rate);
  pnh.param("lost_fast_rate", p->lost.fast_rate, p->lost.fast_rate);
  pnh.param("lost_relocalize", p->lost_relocalize, p->lost_relocalize);
  p->lost.converged_sigma_m = p->converged_sigma_m;
  require(p->lost.slow_rate >= 0.0 && p->lost.slow_rate <= 1.0 && p->lost.fast_rate > 0.0 && p->lost.fast_rate <= 1.0,
          "lost_slow_rate must be in [0, 1] and lost_fast_rate in (0, 1]");
  pf::IntegrityParams& g = p->core.integrity;
  pnh.param("integrity_spread_gain", g.spread_gain, g.spread_gain);
  pnh.param("integrity_floor_m", g.floor_m, g.floor_m);
  pnh.param("integrity_drop_scale", g.drop_scale_nats, g.drop_scale_nats);
  validated(g);
  pf::FitCheckParams& fit = p->core.fit;
  pnh.param("fit_check", fit.enabled, fit.enabled);
  pnh.param("fit_radius_m", fit.radius_m, fit.radius_m);
  pnh.param("fit_step_m", fit.step_m, fit.step_m);
  pnh.param("fit_memory_frames", fit.memory_frames, fit.memory_frames);
  pnh.param("fit_contradiction_nats", fit.contradiction_nats, fit.contradiction_nats);
  pnh.param("fit_min_offset_m", fit.min_offset_m, fit.min_offset_m);
  pnh.param("fit_region_nats", fit.region_nats, fit.region_nats);
  pnh.param("fit_points", fit.points, fit.points);
  validated(fit);
  pnh.param("fit_recover_share", p->core.fit_recover_share, p->core.fit_recover_share);
  pnh.param("fit_recover_margin_nats", p->core.fit_recover_margin_nats, p->core.fit_recover_margin_nats);
  pnh.param("fit_recover_sigma_m", p->core.fit_recover_sigma_m, p->core.fit_recover_sigma_m);
  pnh.param("fit_recover_sigma_rad", p->core.fit_recover_sigma_rad, p->core.fit_recover_sigma_rad);
  require(p->core.fit_recover_share >= 0.0 && p->core.fit_recover_share <= 1.0 && p->core.fit_recover_sigma_m >= 0.0 &&
              p->core.fit_recover_sigma_rad >= 0.0,
          "fit_recover_share must be in [0, 1] and fit_recover_sigma_m, fit_recover_sigma_rad >= 0");
  pnh.param("save_pose_period_s", p->save_pose_period_s, p->save_pose_period_s);
  require(p->save_pose_period_s >= 0.0, "save_pose_period_s must be >= 0 (s; 0 = never)");
  pnh.param("resume", p->resume, p->resume);
  pf::ResumeParams& r = p->resume_params;
  pnh.param("resume_max_age", r.max_age_s, r.max_age_s);
  pnh.param("resume_sigma_growth_xy", r.sigma_growth_xy_mps, r.sigma_growth_xy_mps);
  pnh.param("resume_sigma_growth_yaw", r.sigma_growth_yaw_rps, r.sigma_growth_yaw_rps);
  validated(r);
  readGeoOrigin(pnh, p);
  readCore(pnh, &p->core);
}

}  // namespace satloc
