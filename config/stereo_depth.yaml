# stereo_depth: MR-SGBM disparity and coloured point cloud of a rectified stereo pair.
# Private parameters (~name), read once at start-up. The defaults here equal the core's
# (satloc::stereo::StereoParams, CloudLimits), except threads; every key is optional.

# --- Matching (OpenCV StereoSGBM at each pyramid level) ---
# Pyramid levels: 4 is the paper's MR-SGBM (full, 1/2, 1/4, 1/8 resolution); 1 is plain
# single-level SGBM, for comparison.
levels: 4
# Disparity search range at full resolution (px), rounded up to a multiple of 16. For the
# BumbleBee2 (f 817 px, B 0.12 m) 64 px reaches down to 1.5 m; a coarser level k searches
# num_disparities / 2^k (at least 16).
num_disparities: 64
# Range the full-resolution level itself searches (px, rounded up to a multiple of 16; 0 =
# num_disparities). The coarser levels cover num_disparities for a fraction of the cost; the
# nearest ground the BumbleBee2 sees (its image's bottom row, 1.7 m up) is 3.6 m ahead, at 27 px,
# so 32 px cover the whole road at full resolution and halve the time of that level. Single-level
# SGBM (levels: 1) always searches num_disparities.
fine_disparities: 32
# Matching block side (px, odd, 1..11).
block_size: 5
# SGM smoothness penalties for disparity changes of 1 px (p1) and more (p2), in cost units;
# 0 = OpenCV's recommendation for grey images, 8 * block_size^2 and 32 * block_size^2.
p1: 0
p2: 0
# Matcher of each level: OpenCV's StereoSGBM with 3way (SGBM_3WAY: fast, multi-threaded),
# sgbm (5 directions) or hh4 aggregation; or tsgm, satloc's coarse-to-fine SGM that searches,
# per pixel, an interval around twice the coarser level's disparity (census costs: block_size
# and pre_filter_cap do not apply to it, nor does fine_disparities; its p1/p2 are in census bits).
mode: 3way
# Uniqueness: the best cost must beat the second best by this margin (%); 0 disables it.
uniqueness_ratio: 10
# Clip of the x-derivative prefilter (grey levels, 1..63).
pre_filter_cap: 31
# Left-right consistency: largest difference (px) between the left disparity and the right
# one SGBM derives from the same costs; -1 disables the check.
lr_max_diff: 1
# Speckle filter: connected blobs smaller than this (px at full resolution, scaled by 1/4 per
# level) are removed; 0 disables it.
speckle_window: 100
# Largest disparity step (px) between neighbours inside one blob.
speckle_range: 2.0
# Give disparities to the left band of the image, whose matches lie left of the right image
# (true/false): SGBM never matches it, so its modes pad both images on the left by the search
# range; tsgm costs those matches a flat P1 and lets the paths carry the band's disparity in.
fill_left_border: true
# Hole filling: a coarse level's disparity fills a hole only if it is at most this much (px,
# of the finer level) above the smaller of the nearest valid disparities left and right of it
# in its row, which rejects foreground disparities smeared into occlusions; -1 fills every hole.
fill_max_excess: 1.0
# Region of interest, as fractions of the image height: rows [top, bottom) are matched, the
# rest has no disparity. 0.45 keeps everything from 0.05 of the height above the horizon of a
# level camera (the horizon is at cy, about half the height) down: the road, also uphill (for
# the BumbleBee2 2.7 deg above level, a 9 % climb at 40 m), and what stands on it. The top view
# cuts at the camera height anyway; from 0.4 it saves about a tenth of the matching time.
roi_top_fraction: 0.45
roi_bottom_fraction: 1.0
# Lower edge of the full-resolution level's rows (fraction of the height, above
# roi_top_fraction, at most roi_bottom_fraction); below it the half-resolution level gives the
# disparities (levels > 1 only). For the BumbleBee2 the rows below 0.87 see the road nearer than
# 4.9 m (d > 20 px), where a full-resolution pixel is 6 mm wide, 40 times finer than the top view's
# cells. On 30 paper_2km frames with ground truth: 11 % less matching time, road density 99.99 %
# (was 99.96), bad3 0.09 % (was 0.12), mean error of the near road 0.25 px (was 0.15).
fine_bottom_fraction: 0.87
# Threads of one pair's matching: 0 = OpenCV's thread count (the levels, and stripes of the
# full-resolution level, in parallel; the core's default, for the lowest latency alone), 1 = all
# of it on the node's own callback thread. The node uses 1: in the chain the other core is busy
# with the other nodes' work of the previous frame, and the parallel loop costs CPU (threads
# waiting at its end); in lockstep on paper_2km it took 10-20 ms less CPU a frame.
threads: 1

# mode tsgm only (each finer level searches, per pixel, around twice the disparities of the
# coarser level's 5x5 neighbourhood; the whole range next to a hole there):
search_width: 16     # px: the least interval a pixel searches (rounded up to 16)
search_margin: 2     # px: added on each side of twice the neighbourhood's disparities
sgm_paths: 8         # aggregation paths of the coarser levels, which set the intervals: 4 (horizontal and vertical) or 8 (and the diagonals)
fine_sgm_paths: 4    # paths of the full-resolution level, whose intervals are already narrow: 4 costs half of 8

# --- Point cloud (stereo/points2, in the left image's frame) ---
# Depth limits of the published points (m): Z = fx * B / d. Far points have large errors
# (a 0.25 px error at 40 m is about 4 m with the BumbleBee2).
min_depth: 0.5
max_depth: 40.0

# --- Inputs ---
# Pair the four inputs by nearest stamps instead of equal stamps (true/false).
approximate_sync: false
# Queue length of each input subscription and of the synchronizer (messages).
queue_size: 5
# Period (s) of the check that reports inputs that never arrive or never synchronize
# (for example a missing camera_info), or a /clock that stands still under /use_sim_time;
# images that come again after more than this without any are reported too.
input_check_s: 5.0
# The vehicle frame on the ground: once tf has base_frame -> the left image's frame (the camera's
# height and pitch), the node checks once per calibration that num_disparities reaches the nearest
# ground the camera sees, and warns with the number needed when it does not (a long-focal, wide
# rig such as hd720's needs more than the BumbleBee2's 64).
base_frame: base_link

# --- /diagnostics (diagnostic_updater, under the node's name; once a second, ~diagnostic_period):
# the rate and the stamps of the input, and how many inputs were used or refused, with the last reason.
diagnostic_min_rate: 4.0       # Hz; a slower input is a WARN (the cameras run at 5-30 Hz)
diagnostic_max_rate: 35.0      # Hz; a faster one too
diagnostic_max_delay: 5.0      # s; an input stamped further behind ROS time is a WARN (and any stamp over 1 s ahead)
