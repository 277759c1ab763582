# visual_odometry: stereo visual odometry (StereoScan-like) on the rectified pair.
# Every key is optional; the defaults below are the core's own (satloc::odometry structs).

# --- frames and I/O -------------------------------------------------------------------
odom_frame: odom              # parent frame of vo/odometry and of the tf (odom = base_link at the first frame)
base_frame: base_link         # vehicle frame, child of the pose; the tf base_frame -> camera_frame must exist
camera_frame: ""              # left optical frame; "" = the left image's header.frame_id
publish_tf: true              # broadcast odom -> base_link (turn off when another node owns it)
approximate_sync: false       # pair the 4 topics by ApproximateTime instead of ExactTime
queue_size: 5                 # synchronizer queue length (messages)
max_stamp_difference: 0.005   # s; a larger left/right stamp gap is an unsynced pair: error, frame skipped
max_time_jump: 1.0            # s; a larger gap between frames, forward or back, restarts the odometry (odom stays
                              # continuous); a pair up to this much older than the last (out of order) is dropped
drop_frozen: true             # drop a pair whose left image repeats the last one byte for byte (a hung camera); a
                              # noise-free simulated camera at rest does that too: set false for one
max_row_disparity: 1.5        # px; a larger median row offset of left/right matches warns "not rectified"
tf_timeout: 1.0               # s; wait for the camera extrinsics at each attempt

# --- features (bucketed corners with a Sobel-patch descriptor) ---------------------------
# Corner detector: fast (FAST-9) or min_eigen (Shi-Tomasi, which also finds smooth asphalt grain).
# FAST is the default: offline on the simulated drives (satloc_vo_replay, bench/vo_check.py) it
# drifts as little (paper_2km 0.32 % against 0.22 %, urban 0.07 % against 0.17 %, ci_small 0.86 %
# against 0.99 %, no lost frame) for a fifth of the CPU (14 against 67-79 ms per 1024x768 frame),
# which the 2-core real-time budget of the whole chain needs.
detector: fast
min_eigen_threshold: 2.0e-5   # smallest accepted min-eigenvalue response (OpenCV's normalized units)
eigen_block_px: 5             # px; structure-tensor window of min_eigen
fast_threshold: 10            # grey levels; FAST corner threshold (detector: fast)
bucket_size_px: 32            # px; side of a detection bucket
bucket_max_features: 4        # strongest corners kept per bucket (spreads features over the image)
border_px: 12                 # px; image border without features (descriptor and refinement windows)

# --- circular matching: left(t-1) -> right(t-1) -> right(t) -> left(t) -> left(t-1) -----
max_disparity_px: 128         # px; largest stereo disparity searched
min_disparity_px: 0.1         # px; smallest accepted (refined) disparity, > 0
epipolar_tolerance_px: 2.0    # px; largest row difference of a left/right match
circle_tolerance_px: 1.5      # px; the circle must close this close to its start
search_radius_px: 160.0       # px; temporal half-window without a prediction (first frame, after a miss)
predicted_search_radius_px: 32.0  # px; temporal half-window around the Kalman-predicted position
max_descriptor_distance: 1600 # SAD over the 32-byte descriptor (0..8160); larger = no match
match_bucket_size_px: 48      # px; side of a match bucket on left(t-1)
match_bucket_max: 3           # matches kept per bucket (the most similar circles)
refine_window_px: 11          # px (odd); Lucas-Kanade window of the sub-pixel refinement
refine_max_shift_px: 1.5      # px; a refinement moving a point farther drops the match

# --- motion: RANSAC on 3-point sets, Gauss-Newton on the stereo reprojection error -----
ransac_iterations: 200        # most minimal sets drawn per frame
ransac_confidence: 0.999      # stop drawing once an all-inlier set is this likely drawn
inlier_threshold_px: 1.0      # px; whitened reprojection error (4 coordinates) of an inlier (~3x the pixel noise; 1.5 let moving cars in)
min_inliers: 12               # fewer inliers = lost frame
gauss_newton_iterations: 20   # most Gauss-Newton steps per fit
seed: 42                      # RANSAC seed (runs are deterministic)

# --- Kalman filter: constant acceleration over the 6-DOF velocity ------------------------
kf_jerk_linear: 2.0           # (m/s^3)^2 s; spectral density of the linear jerk
kf_jerk_angular: 0.5          # (rad/s^3)^2 s; spectral density of the angular jerk
use_filtered_motion: false    # integrate the filtered velocity instead of the measured increment
use_prediction: true          # centre the temporal search on the predicted motion
predict_with_acceleration: false  # centre it on v + a dt instead of v (the extrapolated jolts of pitch and turn ends miss twice as far)
retry_window_fraction: 0.75   # a fit that puts >10 % of its points beyond this fraction of predicted_search_radius_px from
                              # their predicted positions is distrusted and the wide windows are searched (periodic facades)
check_rectification: true     # measure the median row offset of stereo matches each frame
max_frames_bridged: 3         # lost frames in a row matched against the last good frame before it is replaced

# --- A step a car can make (issue 13), judged in base_link beyond car_noise_sigmas of the step's own std dev ---
# A step that breaks a limit is rejected as lost (vo/info: rejected, its reason; the Kalman prediction bridges it).
# Off, and agreement_chi2 0, until the worlds sweep has judged them against today's VO (they change its output).
car_check: false              # check each fitted step against the limits below
car_max_slip: 0.5             # m/s; sideways speed of base_link (a car moves along its heading)
car_min_turn_radius: 5.0      # m; the yaw rate may reach |speed| / radius (+ car_yaw_rate_slack)
car_yaw_rate_slack: 0.05      # rad/s; what a car at rest may seem to turn by
car_max_yaw_rate: 1.047       # rad/s; above any speed (60 deg/s; drives reach 45)
car_min_accel: -8.0           # m/s^2; hardest braking
car_max_accel: 5.0            # m/s^2; hardest acceleration
car_noise_sigmas: 3.0         # a limit counts as broken only beyond this many std devs of the step
car_step_noise_floor: 0.1     # m; the step's position std dev is at least this (the fit claims a few cm, but a frame placed
                              # 0.16 m off makes a pair of steps whose correction, rejected, kept the error in)
car_yaw_noise_floor: 0.005    # rad; the same for its yaw
agreement_chi2: 0.0           # > 0: a fit this far (squared Mahalanobis, 6 dof; 22.46 is the 99.9 % quantile) from the
                              # Kalman prediction is accepted with its covariance widened by d^2 / agreement_chi2 (0: never)

# --- /diagnostics (diagnostic_updater, under the node's name; once a second, ~diagnostic_period):
# the rate and the stamps of the input, and how many inputs were used or refused, with the last reason.
diagnostic_min_rate: 4.0       # Hz; a slower input is a WARN (the cameras run at 5-30 Hz)
diagnostic_max_rate: 35.0      # Hz; a faster one too
diagnostic_max_delay: 5.0      # s; an input stamped further behind ROS time is a WARN (and any stamp over 1 s ahead)
