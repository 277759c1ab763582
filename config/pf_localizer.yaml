# pf_localizer: the particle filter of DESIGN §6 as a node. Each vo/odometry message is one
# frame; its distance and yaw change since the previous message are the VO observation.
# Private parameters (~name). Metres, radians, seconds.

# --- Frames (DESIGN §2). The node publishes only map -> odom.
map_frame: map                 # global frame of pf/* and the parent of the map -> odom tf
odom_frame: odom               # visual_odometry's frame; child of map -> odom
base_frame: base_link          # topview/features must be in this frame

# --- Initialization.
# known: particles ~ N(init_pose, diag(init_sigma_xy^2, init_sigma_xy^2, init_sigma_yaw^2)),
#   from ~init_pose [x, y, yaw] if set, else from the first initialpose (whose covariance is
#   used when it is positive definite; otherwise the sigmas below).
# global: uniform over the road mask once the map is in (also the global_localization service).
init_mode: known
# init_pose: [0.0, 0.0, 0.0]
init_sigma_xy: 5.0             # m; std dev of the known start's x and y (without an initialpose covariance)
init_sigma_yaw: 0.0873         # rad (5 deg); std dev of the known start's heading
init_speed: -1.0               # m/s, the particles' starting speed; < 0: that of the first VO step
particles_known: 2000          # particles of a known start (fixed count unless kld)
particles_global: 50000        # particles spread over the road for a global start
# Global localization starts softer: the chamfer scale and noise below replace s_I, sigma_theta_rad
# and sigma_v_mps, VO is the speed control (vo_gain_v 1; each particle's VO scale factor s stays at
# its start value) and the VO factor is off, until the whole
# cloud's position std dev is under global_until_sigma (m).
# Sharper values let lucky wrong particles win before the road's shape has told them apart.
global_s_I: 1.0                # the chamfer scale s_I of the global phase
global_chamfer_background: 1.0 # chamfer_background (below) of the global phase; see the urban aids
global_sigma_theta_rad: 0.01   # rad; heading noise of the global phase (for sigma_theta_rad)
global_sigma_v_mps: 2.5        # m/s; speed noise of the global phase (for sigma_v_mps)
global_until_sigma: 2.0        # m; the global phase ends when the cloud's position std dev is under this ...
global_until_frames: 100       # ... for this many frames in a row
global_kld: true               # KLD-sampling after the global phase, so the 50k particles shrink
# Aids for self-similar maps (an urban grid), on by default. pf_replay of inputs recorded beside
# localize --lockstep, seeds 1 / 2 / 3, loads 4.5-8 (other engineers' jobs):
# - urban --init global: converged after 11.3 / 10.0 / 13.4 s, online ATE 0.66 / 0.60 / 0.69 m,
#   max 2.84 / 2.77 / 3.02 m, heading max 1.93 / 1.68 / 1.67 deg, smoothed ATE 0.60 / 0.54 / 0.62 m;
# - demo --init global: 6.3 / 6.5 / 7.2 s, ATE 0.37 / 0.37 / 0.33 m, max 1.15 / 1.12 / 1.07 m,
#   heading max 0.56 / 0.61 / 0.65 deg;
# - paper_2km --init known: ATE 0.33 / 0.33 / 0.35 m, max 1.05 / 1.43 / 1.16 m, heading max
#   0.73 / 0.75 / 0.72 deg, smoothed ATE 0.38 / 0.36 / 0.38 m; ci_small --init global 4.6-4.9 s;
# - pf_localizer.test (VO 3 % long, 0.5 deg/s yaw drift), final error 0.58 / 1.62 / 0.52 m (seeds 4, 5:
#   0.86, 1.48 m);
# - localize --lockstep (seed 1): urban --init global converged after 10.3 s, ATE 0.69 m, max 3.15 m,
#   heading max 1.83 deg; demo --init global 6.3 s, ATE 0.32 m, max 1.06 m, heading max 0.64 deg;
#   paper_2km --init known ATE 0.33 m, max 1.05 m, heading max 0.72 deg, smoothed ATE 0.34 m;
# - urban's global phase: median 94 ms a frame at 50k particles (pf_replay, load 1.4-1.9; 186 ms at
#   load 1.6-3.3 and 250-350 ms at 5-8, with other jobs on the 2 cores).
# With the old defaults (global_s_I 0.3, no background, no hypotheses) urban locks 140-300 m off
# (views on crosswalks beat the truth within 1-4 s). What the others are for, and what failed:
# - global_chamfer_background 1.0, global_s_I 1.0, global_hypotheses true, road_heading_share 0.8
#   find urban's block; with global_until_frames 300 the soft phase lasted to 135 s (heading max
#   3.5-3.6 deg) and never ended on demo; 50 left urban a 3.2 deg heading jump where it ended.
# - global_sigma_theta_rad 0.01, min_particles 2000, sigma_theta_rad 0.001 (0.004 was worse).
# - The speed: vo_gain_v 0 (a speed memory) drifts 4.5-5 m along urban's road at 100 s; plain
#   vo_gain_v 1 (s fixed at 1) fails pf_localizer.test (6.4 m). Hence the VO scale factor s, which
#   starts only once the cloud is within 1 m (vo_scale_start_sigma), with a walk that fades
#   (sigma_vo_scale_early). At 90-105 s of urban the map cannot tell the truth from a pose 2 m
#   behind it (the truth's frame likelihood wins in only 27 % of the frames), and a fast walk
#   lets s follow that. Spread from the start (0.03 with a walk of 0.0005) pairs wrong positions
#   with wrong s while the features are few: pf_localizer.test 1.5 / 8.7 / 13.8 m off. A constant
#   walk that passes the test (0.002-0.01) loses urban there (converged only after 103 s); 0.001
#   has max 4.6 m and heading max 2.6 deg. Started late with a constant 0.0005: urban seed 3
#   heading max 2.49 deg (s 0.977 after 100 s); early walk fading over 100 frames to 0.0001: the
#   test fails with seed 3 (4.9 m; 6.6 m with sigma_vo_scale_init 0.01; 6.4 m with 0.01 and the
#   fading over 200 frames).
# - Blackouts: with vo_gain_v 1 the cloud that a blackout spread along the road locked on the first
#   place the map favoured (the fault suite's kill_nodelet_manager, 4.6 s without vision on demo:
#   12-25 m off in two runs). Hence the reacquisition (reacquire_vo_gain_v 0): a speed memory until
#   the cloud has converged again. bench/pf_blackouts.py (4.6 s cut out of the recorded inputs at
#   each start; passed: under 3 m from 5 to 40 s after): demo 4 of 7 and paper_2km 4 of 5 with it,
#   3 of 7 and 2 of 5 without it, 5 of 7 and 4 of 5 under the old defaults. The rest are 4.1 m off,
#   lock on a place 8-13 m along the road (demo's dashed lines repeat about so), or are 3.5 m off. On urban (known
#   start, blackouts at 20-120 s) 4-5 of 6 are lost under each of the three: the car turns by 70-90
#   deg at an intersection during three of them, which dead reckoning cannot follow, and only a new
#   global localization (lost_relocalize) would find it.
road_heading_share: 0.8        # share of the poses drawn on the road (global start, recovery) that take the road's direction, either way
road_heading_sigma_rad: 0.1    # rad; heading noise about the road's direction
global_hypotheses: true        # in the global phase, resample each hypothesis with its own total weight (a lighter right one survives)
hypothesis_cell_m: 5.0         # m; particles in linked cells of this size (and hypothesis_cell_rad) form one hypothesis
hypothesis_cell_rad: 0.7854    # rad (45 deg); the heading size of those cells
hypothesis_min_particles: 100  # particles each hypothesis keeps at resampling, whatever its weight
hypothesis_min_share: 1.0e-6   # a hypothesis lighter than this share of the heaviest is dropped
max_hypotheses: 100            # at most this many hypotheses (the heaviest) are kept

# --- Timing.
transform_tolerance: 0.1       # s; map -> odom is future-dated by this, as amcl does
max_vo_gap: 0.5                # s; a longer gap between VO messages is reported (the motion noise grows with it)
max_time_jump_back: 1.0        # s; VO older than the last frame by more (a bag loop, a clock set back) restarts the time line:
                               # the trajectories so far go to trajectory_pf_*.before_<stamp>.tum and the filter carries on
                               # around its last estimate (after a loop, send initialpose or use global localization);
                               # a smaller step back (out of order) is dropped
# A VO step that cannot be trusted is taken as unobserved: the particles move by their own
# speeds and the motion noise, without the VO factor. That is the step into a frame whose
# twist covariance is -1 (visual_odometry restarted, after a gap or a rejected frame), and
# any step faster than these (another VO that jumps back to its origin when it resets).
max_vo_speed: 70.0             # m/s; a VO step faster than this is a jump, not a motion: unobserved
max_vo_yaw_rate: 3.0           # rad/s; a VO step turning faster than this is a jump too
max_vo_step: 1.0               # s; a VO step over a longer gap is unobserved too: visual_odometry restarts over gaps longer
                               # than its ~max_time_jump (1 s), and the restart's own message can be lost (a respawned
                               # visual_odometry publishes it before pf_localizer has reconnected): its odom then shows the
                               # car at rest over the gap (the nodelet manager killed on demo: 45 m off for good without this)
sigma_accel_unobserved: 1.0    # m/s^2; across an unobserved step the speed changes by N(0, (this dt)^2): with the exploration
                               # noise instead (sigma_v_mps) a 5 s blackout spread the cloud over 90 m (demo: 10 m off for a
                               # minute; with this, back under 1 m within 2 s)
sigma_yaw_rate_unobserved: 0.1 # rad/s; and the heading by N(0, (this dt)^2)
features_timeout: 1.0          # s of VO time that a frame waits for its top view before it is weighed without one (above the
                               # top view's p95 latency at rate 1 on paper_2km, 0.6 s: with 0.3 late views were lost to the filter)
stamp_tolerance: 0.005         # s; top view and VO stamps closer than this belong to one frame

# --- Map layers (must match map_server's parameters of the same name).
distance_max_m: 2.0            # full scale of map/satellite_features_distance (the chamfer's truncation)
road_floor: 0.001              # I_RD floor: cells round to whole percent, so the floor comes in as 0

# --- GPS (optional gps/fix through the map's geo origin).
# The geo origin comes from geo_origin_lat/geo_origin_lon (degrees, geo_origin_alt m), or else
# from the bundle's map.yaml given as ~map. Without either, gps/fix is ignored and pf/fix is
# not published.
# geo_origin_lat: 40.52
# geo_origin_lon: -74.46
# map: /path/to/bundle
gps_sigma: 5.0                 # m, for fixes without a covariance
gps_max_age: 0.5               # s, a fix further from the frame's stamp is not used

# --- Outputs.
converged_sigma: 2.0           # pf/info says converged when the position std dev is below (m)
max_published_particles: 2000  # pf/particles is subsampled to about this many
publish_tf: true               # broadcast map -> odom; false when another node (robot_localization) fuses pf/pose
                               # and publishes it (cloud_mapper then reads whichever node's map -> odom)
path_max_poses: 10000          # pf/path keeps at most this many poses: when full, every second one goes, so the whole
                               # drive stays drawn at one even spacing (0: no bound; an hour at 10 Hz is 36,000 poses)
path_publish_rate: 2.0         # Hz; pf/path is republished at most this often, in stamp time (0: with every pose)
fix_altitude_sigma: 10.0       # m; pf/fix's up std dev (its covariance is APPROXIMATED: east/north from the protection
                               # radius, up from this, since the map is a plane at the origin's altitude)
# output_dir: /path/to/OUT     # ~save_trajectory (and shutdown) write trajectory_pf_{online,smoothed}.tum here

# --- Kidnapping (issue 11). pf/info says "lost" (lost: true, level WARN; ERROR after 30 s) from the frame where the
# fast average of the frame's log likelihood falls lost_drop below its slow average (a teleported car: -14 to -31
# against -2 to -6 on demo), until the whole cloud, spread again since (lost_relocalize, or augmented MCL's
# recovery particles), has stayed within converged_sigma for 10 frames; both are logged. Without either the
# filter stays lost until an initialpose or global_localization.
# A filter locked onto a wrong stretch of a self-similar road sees nearly the right one's likelihood, so the
# fall itself is the signal.
lost_drop: 5.0                 # nats; lost when the fast average falls this far below the slow one (0: never lost)
lost_slow_rate: 0.01           # per frame; rate of the slow average (about 10 s at 10 Hz)
lost_fast_rate: 0.3            # per frame; rate of the fast average (about 0.3 s)
lost_relocalize: false         # lost: global localization again with particles_global (the paths so far are kept)

# --- Integrity (issue 13). With every pf/pose a protection radius: the radius around the estimate that holds the
# true position with 95 % and 99 % probability (pf/info radius95_m, radius99_m; the pose covariance's x, y block is
# widened until its 95 % circle is radius95; output_dir/integrity.csv). It is the radius of the whole weighted cloud
# (a second mode counts) or of the estimate's covariance, whichever is larger, times integrity_spread_gain, widened by
# 1 + drop / integrity_drop_scale while the frame likelihood's fast average lies `drop` nats below its slow one.
integrity_spread_gain: 1.0     # times the cloud's radius: resampling keeps a cloud tighter than its true error
integrity_floor_m: 0.5         # m; the radii are never smaller (the maps' own registration error)
integrity_drop_scale: 5.0      # nats; the radii double at a drop of this much (<= 0: no widening)

# --- Contradiction (issue 13, part 3). A filter locked onto a wrong place keeps a tight cloud and nearly the
# likelihood it had when right, so neither the radius nor lost_drop shows it. With fit_check, each frame's road and
# chamfer factors are also scored at a grid of offsets (east, north; every fit_step_m within fit_radius_m) around the
# estimate, and each offset keeps a fading sum (about fit_memory_frames frames) of its log likelihood ratio against
# the estimate: a wrong lock follows VO from a wrong start, so it stays displaced from the truth by the same map-frame
# offset, through turns too. An offset at least fit_min_offset_m away whose sum exceeds fit_contradiction_nats
# contradicts the estimate: lost in pf/info and integrity.csv. The radii reach out to it as its sum grows, and cover
# the whole disc (fit_radius_m) once it contradicts: the truth may lie beyond the best probe. With
# fit_recover_share > 0 that share of the particles then moves, half around the offset (fit_recover_sigma_m,
# fit_recover_sigma_rad), half evenly over the probes' disc, and the sums start over, if the offset is unambiguous
# (fit_recover_margin_nats above every place farther than fit_min_offset_m from it). Off until the worlds sweep
# judges it (a default changes only so); config/trials/fit_check.yaml turns it on. fit_region_nats > 0 also makes the
# radii a likelihood-ratio region: radius95 reaches every probe whose sum lies within fit_region_nats of the best
# (the places the observations cannot tell apart: on a road the map cannot place the car along, far along it).
fit_check: false               # score the observations around the estimate (about 450 probes a frame)
fit_radius_m: 12.0             # m; probes within this of the estimate (a wrong lock slides along the road)
fit_step_m: 1.0                # m; between probes
fit_memory_frames: 50.0        # frames; the sums fade by 1 - 1/50 a frame
fit_contradiction_nats: 60.0   # nats; an offset this much more likely than the estimate contradicts it
fit_region_nats: 0.0           # nats; radius95 reaches every probe within this of the best (0: the cloud's radius only)
fit_points: 0                  # top-view points a probe scores (an even subsample; 0: the chamfer's max_chamfer_points)
fit_min_offset_m: 3.0          # m; nearer offsets are the estimate's own spread, never a verdict
fit_recover_share: 0.0         # share of the particles moved to a contradicting offset (0: only flag it)
fit_recover_margin_nats: 30.0  # nats; ... only if the offset beats every place fit_min_offset_m from it by this (unambiguous)
fit_recover_sigma_m: 1.0       # m; their spread around it
fit_recover_sigma_rad: 0.03    # rad; their heading spread

# --- Resume after a crash (amcl's save_pose_rate; issue 11). The estimate (x, y, yaw, its covariance,
# the particles' mean speed, the stamp and VO's odom pose) is saved on the parameter server as
# ~saved_pose, which outlives the node (a kill -9 and a respawn find it there), and, with output_dir,
# atomically in output_dir/pf_saved_pose.yaml, which outlives the master too. Not during global
# localization (its estimate means little yet).
save_pose_period_s: 1.0        # s of the drive's stamps between saves (0 = never)
resume: false                  # on start, initialize as known around the newer usable saved pose, carried to the
                               # first frame by VO's motion since (or dead-reckoned when VO restarted too); it takes
                               # precedence over init_pose and init_mode. None, garbage or too old: a warning, then
                               # the usual initialization
resume_max_age: 30.0           # s; an older saved pose is not used (nor one stamped after the first frame: another run)
resume_sigma_growth_xy: 1.0    # m/s; the saved position std dev grows by this per s of age
resume_sigma_growth_yaw: 0.05  # the saved heading std dev grows by this many rad per s of age

# --- Motion model (noise per nominal frame, scaled by sqrt(dt / nominal_dt_s)).
sigma_theta_rad: 0.001         # rad; std dev of the heading noise e_theta per nominal frame
sigma_v_mps: 0.3               # m/s; std dev of the speed noise e_v per nominal frame
nominal_dt_s: 0.1              # s; the frame interval the sigmas are given for
vo_gain: 1.0                   # heading: 1 follows the VO yaw change; 0 the paper's random walk (then use vo_weight)
# The speed (a departure from DESIGN §6's v' = v + e_v): v' = (1 - vo_gain_v) v + vo_gain_v s' dd_obs/dt + e_v,
# s' = clip(s + e_s, vo_scale_min, vo_scale_max), e_s ~ N(0, walk^2 dt / nominal_dt_s), s a parameter of each particle.
vo_gain_v: 1.0                 # 0: the paper's random walk, which keeps a speed per particle (the filter learns the VO's
                               # scale error from the map, but drifts along urban's road); 1: s times the VO speed each frame
sigma_vo_scale: 0.0001         # per nominal frame; the late random walk of each particle's VO scale factor s (with vo_gain_v
                               # 1: VO's accelerations at once, and the map selects the s that undoes VO's scale error); 0 and
                               # sigma_vo_scale_early 0: s stays as drawn
sigma_vo_scale_init: 0.03      # std dev of s about 1 when the scale model starts (see vo_scale_start_sigma); see the urban aids
vo_scale_start_sigma: 1.0      # m; > 0: s stays 1 (no spread, no walk) until the whole cloud's position std dev has been
                               # under this for vo_scale_start_frames frames in a row after the global phase; then s is
                               # drawn from N(1, sigma_vo_scale_init) and walks (0: from initialization)
vo_scale_start_frames: 10      # frames in a row for vo_scale_start_sigma
sigma_vo_scale_early: 0.003    # per nominal frame; k tracking frames after s started, its walk is sigma_vo_scale +
                               # (this - sigma_vo_scale) exp(-k / vo_scale_early_frames): fast enough to find VO's scale
                               # error early, slow later where the map cannot tell positions along the road apart (0: off)
vo_scale_early_frames: 200.0   # frames; the fading of sigma_vo_scale_early
reacquire_vo_gain_v: 0.0       # after a known start and after a step VO did not see (a blackout, a VO restart),
                               # tracking takes this vo_gain_v until the cloud's position std dev has been under
                               # reacquire_until_sigma for reacquire_frames frames in a row, and the VO scale model
                               # waits: a speed memory lets a wide cloud drift to the truth, where with vo_gain_v 1
                               # it stays on the first place the map favours (ci_small's 5 m start peaked at 3.6 m
                               # at 2-3 s, 1.5 m with it; < 0: off); see the blackouts in the aids above
reacquire_until_sigma: 1.0     # m
reacquire_frames: 30           # frames in a row
vo_scale_min: 0.8              # bounds of s
vo_scale_max: 1.25

# --- Weight factors. A weight of 0 switches its factor off; others temper its log.
vo_weight: 1.0                 # VO agreement exp(-dtheta^2/s_theta - dd^2/s_d)
s_theta: 1.0                   # rad^2; wide, because with vo_gain 1 the yaw term would only undo the exploring noise
s_d: 0.05                      # m^2: 0.22 m per frame, so a VO that reads 2 % short is not forced on the speed
road_weight: 1.0               # road likelihood I_RD
chamfer_weight: 1.0            # satellite chamfer exp(-C / (s_I C_max))
s_I: 0.1                       # exp(-C / (s_I C_max)): 1 / (0.1 * 2 m) = 5 per metre of mean distance
max_chamfer_points: 400        # top-view points per particle (evenly subsampled)
chamfer_background: 0.0        # beta in [0, 1]: weigh C - beta C_bg, C_bg the chamfer of a lattice over the top
                               # view's footprint at the same pose, so that feature-dense places (crosswalks)
                               # do not attract every view (tracking; global_chamfer_background for the global phase)
gps_weight: 1.0                # exponent of the GPS factor (with gps/fix)
outside_likelihood: 0.0001     # I_RD for particles off the map

# --- Resampling.
ess_fraction: 0.5              # resample when ESS < ess_fraction * count
kld: false                     # KLD-sampling of the count (global localization always uses it: global_kld)
kld_epsilon: 0.02              # KLD-sampling's error bound
kld_z: 2.33                    # KLD-sampling's upper standard normal quantile (2.33: 99 %)
kld_cell_m: 1.0                # m; KLD histogram bin in x and y
kld_cell_rad: 0.1745           # rad; KLD histogram bin in heading
min_particles: 2000            # fewest particles KLD-sampling keeps
max_particles: 50000           # most particles KLD-sampling draws
alpha_slow: 0.0                # augmented MCL recovery (0: off)
alpha_fast: 0.0                # augmented MCL: fast average rate of the likelihood
recovery_min_share: 0.01       # recovery particles only when their share 1 - w_fast / w_slow exceeds this

# --- Estimate (mode tracking with hysteresis).
max_modes: 3                   # modes extracted per frame for the online estimate
mode_cell_m: 4.0               # m; coarse grid cell that finds the mode seeds
mode_radius_m: 6.0             # m; particles within this of a seed form its mode
mode_gate_m: 8.0               # m; a mode within this of a track updates it
switch_ratio: 2.0              # another track must outweigh the output's by this factor ...
switch_frames: 5               # ... for this many frames in a row before the output switches

# --- Determinism.
seed: 1                        # RNG seed (runs are deterministic)
threads_chunks: 16             # fixed chunking: results do not depend on the core count
keep_ancestry: true            # needed for the smoothed trajectory
prune_every: 50                # frames between prunings of the ancestry (0 = never)
