# pf_localizer: the particle filter of DESIGN §6 as a node. Each vo/odometry message is one
# frame; its distance and yaw change since the previous message are the VO observation.
# Private parameters (~name). Metres, radians, seconds.

# --- Frames (DESIGN §2). The node publishes only map -> odom.
map_frame: map
odom_frame: odom
base_frame: base_link          # topview/features must be in this frame

# --- Initialization.
# known: particles ~ N(init_pose, diag(init_sigma_xy^2, init_sigma_xy^2, init_sigma_yaw^2)),
#   from ~init_pose [x, y, yaw] if set, else from the first initialpose (whose covariance is
#   used when it is positive definite; otherwise the sigmas below).
# global: uniform over the road mask once the map is in (also the global_localization service).
init_mode: known
# init_pose: [0.0, 0.0, 0.0]
init_sigma_xy: 5.0             # m
init_sigma_yaw: 0.0873         # rad (5 deg)
init_speed: -1.0               # m/s, the particles' starting speed; < 0: that of the first VO step
particles_known: 2000
particles_global: 50000
# Global localization starts softer: the chamfer scale and noise below replace s_I, sigma_theta_rad
# and sigma_v_mps, VO is the speed control (vo_gain_v 1) and the VO factor is off, until the whole
# cloud's position std dev is under global_until_sigma (m).
# Sharper values let lucky wrong particles win before the road's shape has told them apart.
global_s_I: 1.0                # urban (synthetic inputs on the urban map): 0.3 and 0.6 locked onto a block 130 m off, 1.0 converged
global_sigma_theta_rad: 0.03
global_sigma_v_mps: 2.5
global_until_sigma: 2.0
global_until_frames: 100       # ... for this many frames in a row (10 s at 10 Hz: the urban grid needs the time)
global_kld: true               # KLD-sampling after the global phase, so the 50k particles shrink
# During the global phase, resampling can keep several hypotheses alive: the particles are grouped
# into hypotheses (blobs linked through cells of hypothesis_cell_m x hypothesis_cell_m x
# hypothesis_cell_rad); each keeps its total weight and at least hypothesis_min_particles, until its
# share falls below hypothesis_min_share of the heaviest (at most max_hypotheses, the heaviest, kept).
# Poses drawn on the road (global init, recovery) take the road's direction, either way, with this
# probability (noise road_heading_sigma_rad) where the road map shows one; others a uniform heading.
road_heading_share: 0.8        # urban: 0 never put a particle near the truth with its heading among 50k
road_heading_sigma_rad: 0.1    # rad
global_hypotheses: true
hypothesis_cell_m: 5.0         # m
hypothesis_cell_rad: 0.7854    # rad (45 deg)
hypothesis_min_particles: 100
hypothesis_min_share: 1.0e-6
max_hypotheses: 100

# --- Timing.
transform_tolerance: 0.1       # map -> odom is future-dated by this, as amcl does
max_vo_gap: 0.5                # a longer gap between VO messages is reported (the motion noise grows with it)
features_timeout: 0.3          # VO time a frame waits for its top view before it is weighed without one
stamp_tolerance: 0.005         # top view and VO stamps closer than this belong to one frame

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
# output_dir: /path/to/OUT     # ~save_trajectory (and shutdown) write trajectory_pf_{online,smoothed}.tum here

# --- Motion model (noise per nominal frame, scaled by sqrt(dt / nominal_dt_s)).
sigma_theta_rad: 0.002
sigma_v_mps: 0.3
nominal_dt_s: 0.1
vo_gain: 1.0                   # heading: 1 follows the VO yaw change; 0 the paper's random walk (then use vo_weight)
vo_gain_v: 0.0                 # speed: 0 the paper's random walk, which keeps a speed per particle, so the
                               # filter learns the VO's scale error from the map (1: the VO speed each frame)

# --- Weight factors. A weight of 0 switches its factor off; others temper its log.
vo_weight: 1.0                 # VO agreement exp(-dtheta^2/s_theta - dd^2/s_d)
s_theta: 1.0                   # rad^2; wide, because with vo_gain 1 the yaw term would only undo the exploring noise
s_d: 0.05                      # m^2: 0.22 m per frame, so a VO that reads 2 % short is not forced on the speed
road_weight: 1.0               # road likelihood I_RD
chamfer_weight: 1.0            # satellite chamfer exp(-C / (s_I C_max))
s_I: 0.1                       # exp(-C / (s_I C_max)): 1 / (0.1 * 2 m) = 5 per metre of mean distance
max_chamfer_points: 400        # top-view points per particle (evenly subsampled)
gps_weight: 1.0
outside_likelihood: 0.0001     # I_RD for particles off the map

# --- Resampling.
ess_fraction: 0.5              # resample when ESS < ess_fraction * count
kld: false                     # KLD-sampling of the count (global localization always uses it: global_kld)
kld_epsilon: 0.02
kld_z: 2.33
kld_cell_m: 1.0
kld_cell_rad: 0.1745
min_particles: 300
max_particles: 50000
alpha_slow: 0.0                # augmented MCL recovery (0: off)
alpha_fast: 0.0
recovery_min_share: 0.01

# --- Estimate (mode tracking with hysteresis).
max_modes: 3
mode_cell_m: 4.0
mode_radius_m: 6.0
mode_gate_m: 8.0
switch_ratio: 2.0
switch_frames: 5

# --- Determinism.
seed: 1
threads_chunks: 16             # fixed chunking: results do not depend on the core count
keep_ancestry: true            # needed for the smoothed trajectory
prune_every: 50
