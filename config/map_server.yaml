# map_server: serves a map bundle (DESIGN §4) as latched layers in the map frame.
# Private parameters (~name). Distances are in metres, intensities in grey levels 0-255.

# Required. The map bundle folder, or its map.yaml. Relative image paths in map.yaml are
# resolved against the YAML's own folder, as in ROS map_server.
# map: /path/to/bundle

# Frame id of every published layer. The map frame is the local ENU plane at geo_origin.
frame_id: map

# Largest accepted image side, in pixels, checked from the file header before decoding
# (guards against decompression bombs). A georeferenced image is also refused if its
# resampled grid would exceed it.
max_image_side: 20000

# The layers are built once and cached on disk, in a file named by a hash of the bundle's
# files (path, size, modification time) and of every parameter below. Default folder:
# $ROS_HOME/satloc/map_cache (~/.ros/satloc/map_cache).
use_cache: true
# cache_dir: /path/to/cache

# Layers with a side over this many pixels also go out downsampled (area average, by a
# whole factor) on map/preview/<layer>, for rviz. 0 turns the previews off.
preview_max_side: 2048

# On-road visual features (map/satellite_features): config/features.yaml, loaded into
# ~features/ by the launch file, because the top view builder must threshold its views
# with the very same parameters.

# map/satellite_features_distance (I_MDT): the distance to the nearest feature, clipped at
# distance_max_m and published as 100 * d / distance_max_m. The clip is also the chamfer's
# truncation (C_max): a top-view feature farther than this from every satellite feature
# costs the same wherever the particle is, so features the satellite cannot show (bushes,
# lines its blur erases) do not pull the filter. 10 m pulled it 47 m off on ci_small.
distance_max_m: 2.0

# map/road_likelihood (I_RD): 100 * max(exp(-d / road_lambda_m), road_floor), d the
# distance to the road mask. The floor keeps off-road particles alive but penalized.
road_lambda_m: 3.0
road_floor: 0.001
