# topview_builder: the paper's metric top view of each stereo cloud (stereo/points2),
# accumulated over the last K frames with the VO poses, in base_link at the map's scale.
# The defaults are the core's own (satloc::topview::TopViewParams). The feature operator's
# parameters come from config/features.yaml, loaded into ~features/ by the launch file.

# --- grid -----------------------------------------------------------------------------------
resolution: 0.25          # m per cell; REQUIRED, must equal the map bundle's resolution (map.yaml)
forward_m: 40.0           # m; grid extent ahead of base_link (grid x from -behind_m to forward_m)
behind_m: 10.0            # m; grid extent behind base_link (road already passed, from older frames)
lateral_m: 20.0           # m; total grid width, centred on base_link (y from -lateral_m/2 to +lateral_m/2)

# --- which points count -------------------------------------------------------------------
max_range_m: 40.0         # m; points farther (horizontal distance from base_link) are dropped
max_width_m: 10.0         # m; points with |y| larger are dropped
above_camera_margin_m: 0.0  # m; points higher than the camera (its tf z in base_link) + this are dropped
min_points: 1             # points a cell needs in one frame to count as seen
lowest_z: false           # true: a cell shows its lowest point (removes cars and people; for overlays)

# --- accumulation -------------------------------------------------------------------------
accumulate: true          # false: each view is the current frame alone (no odom tf needed)
frames: 10                # K, frames accumulated (the paper: 5 to 20)
decay: 0.7                # weight per frame of age: newest 1, then 0.7, 0.49 ... (alpha = 1 - decay)
max_time_jump: 1.0        # s; a larger gap between clouds, or a step back, restarts the accumulation
max_pose_jump_m: 5.0      # m; a larger odom step between two clouds (a VO reset) restarts the accumulation

# --- frames and tf ------------------------------------------------------------------------
base_frame: base_link     # vehicle frame of the outputs; tf base_frame <- the cloud's frame must exist
odom_frame: odom          # tf odom_frame <- base_frame (visual_odometry) places the older frames
tf_timeout: 0.2           # s; wait for a transform at the cloud's stamp (without odom the frame is published alone)

# --- /diagnostics (diagnostic_updater, under the node's name; once a second, ~diagnostic_period):
# the rate and the stamps of the input, and how many inputs were used or refused, with the last reason.
diagnostic_min_rate: 4.0       # Hz; a slower input is a WARN (the cameras run at 5-30 Hz)
diagnostic_max_rate: 35.0      # Hz; a faster one too
diagnostic_max_delay: 5.0      # s; an input stamped further behind ROS time is a WARN (and any stamp over 1 s ahead)
