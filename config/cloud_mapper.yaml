# cloud_mapper: merges each stereo cloud (stereo/points2) into the 3D map of the drive and
# pastes it into the road overlay, at the pose from tf (map <- the cloud's frame). build_map
# --config reads the same merge and overlay keys. The defaults are the core's own
# (satloc::mapping::CloudMapParams and OverlayParams).

# --- 3D map: an x-y grid with separate z clusters per cell ----------------------------------
cell_size: 0.05              # m; x-y cell side
z_tolerance: 0.10            # m; a point within this of a cluster's mean z merges into it (mean position, colour, count)
max_clusters_per_cell: 8     # beyond this many z clusters in a cell, a point merges into the nearest one
max_clusters: 50000000       # memory bound: 24 bytes a cluster (+4.25 KB per 1.6 x 1.6 m tile); beyond it, new clusters are dropped
max_range_m: 0.0             # m from the camera (the cloud frame's origin); farther points are not merged (0 = no limit)
range_weight_power: 2.0      # a point weighs (1 m / range)^this in its cluster's means (stereo's height error grows with
                             # the range: 2 = inverse variance); 0 = every point alike
merge_range_m: 15.0          # m from the camera; a farther point only opens a cell that no cluster holds yet (else it is
                             # dropped, counted); at export a cluster seen only beyond this is left out beside a nearer one
                             # (0 = no limit)
drop_passed_objects: true    # export filter: a cluster seen in fewer than min_cluster_frames frames is left out when a
                             # lower one of its cell was seen after its last frame (the road under a car that drove on)
drop_floating_transients: true  # export filter: a cluster seen in fewer than min_cluster_frames frames, within merge_range_m,
                             # more than transient_height_m above the ground near it (the lowest cluster seen in at least
                             # min_cluster_frames frames within transient_radius_m) is left out, even as its cell's only one
                             # (a car over road that no frame saw: one alongside or oncoming); static structure that near
                             # is seen in more frames
transient_height_m: 0.5      # m; how far above the ground near it a transient floats
transient_radius_m: 0.5      # m; how far the ground is looked for (in 0.2 m blocks at 5 cm cells; at most 32 cells)
min_cluster_frames: 3        # export filter: a cluster seen in fewer frames beside one seen in at least this many is left
                             # out (a passing car, a one-frame outlier); 1 = off
min_cluster_points: 2        # export filter: a cluster of fewer points beside a heavier one in its cell is left out of
                             # map/cloud and the files (an outlier). The export filters apply in turn (merge range, frames,
                             # points), each only where a cluster of the cell passes it, so no cell is lost
                             # (only the floating transients, which go first, may empty a cell)
point_spacing_m: 0.025       # m; 0 = off, at most cell_size. Before the merge and the overlay, consecutive points of a
                             # cloud (neighbouring pixels of a row) within this of their run's first point become one
                             # point (the run's mean, weighted by its length): near the camera a cell holds dozens

# --- overlay: top views on the satellite map, the lowest z of each pixel kept -----------------
overlay_resolution: 0.05     # m per pixel; must divide the satellite's resolution (map/satellite) by an integer
overlay_max_range_m: 25.0    # m; points farther from base_link (horizontally) are not pasted
overlay_max_height_m: 1.7    # m; points higher above base_link are not pasted (the top view's camera-height cut)
overlay_alpha: 1.0           # 0..1; opacity of the pasted pixels over the upsampled satellite image
overlay_margin_m: 10.0       # m; the saved overlay is the driven corridor's bounding box plus this
overlay_max_tiles: 3000      # memory bound: 256 x 256-pixel tiles of about 512 KB; beyond it, points are not pasted

# --- frames, tf, outputs ----------------------------------------------------------------------
map_frame: map               # frame of map/cloud and the overlay; tf map_frame <- the cloud's frame must exist
base_frame: base_link        # vehicle frame; its pose limits what is pasted and centres map/overlay
tf_timeout: 0.1              # s; wait for the transforms at the cloud's stamp (else the cloud is skipped)
publish_period: 2.0          # s of cloud stamps; map/cloud and map/overlay at most this often (only with subscribers)
overlay_window_m: 100.0      # m; map/overlay is this square of the overlay around the vehicle
save_dir: cloud_mapper       # ~save writes cloud.ply, overlay.png (+ .pgw, .yaml) here; relative = to ROS_HOME

# --- /diagnostics (diagnostic_updater, under the node's name; once a second, ~diagnostic_period):
# the rate and the stamps of the input, and how many inputs were used or refused, with the last reason.
diagnostic_min_rate: 4.0       # Hz; a slower input is a WARN (the cameras run at 5-30 Hz)
diagnostic_max_rate: 35.0      # Hz; a faster one too
diagnostic_max_delay: 5.0      # s; an input stamped further behind ROS time is a WARN (and any stamp over 1 s ahead)
