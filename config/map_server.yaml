# map_server: serves a map bundle (DESIGN §4) as latched layers in the map frame.
# Private parameters (~name).

# Required. The map bundle folder, or its map.yaml. Relative image paths in map.yaml are
# resolved against the YAML's own folder, as in ROS map_server.
# map: /path/to/bundle

# Frame id of every published layer. The map frame is the local ENU plane at geo_origin.
frame_id: map

# Largest accepted image side, in pixels, checked from the file header before decoding
# (guards against decompression bombs). A georeferenced image is also refused if its
# resampled grid would exceed it.
max_image_side: 20000
