# The on-road visual feature operator (satloc::maps::thresholdFeatures), shared by
# map_server (the thresholded satellite map, I_TT of the map) and topview_builder (the
# thresholded top view, I_TT). Both load this file into their ~features/ namespace, so
# the two kinds of features are cut alike and can be matched by chamfer distance.
# Lengths in metres, intensities in grey levels 0-255.

# global: intensity > global_threshold (the paper). tophat: intensity more than
# tophat_threshold above the local background, which copes with shadows and the
# satellite's colour shifts.
mode: tophat
global_threshold: 190.0     # grey level, for mode global
tophat_radius_m: 0.6        # m; bright features wider than about twice this are background
tophat_threshold: 20.0      # grey levels above the local background (in the top view)
# The same on the satellite map (map_server only). Its blur (0.25 m ground sample distance
# and the optics) halves the contrast of 10-15 cm markings that the top view sees sharp;
# on ci_small a common 30 left the satellite with 836 feature cells over 300 m of road and
# the chamfer factor pulled the filter 47 m off (PF notes in README).
satellite_tophat_threshold: 10.0
dark_features: false        # also keep features darker than their surroundings (tar patches)
region_margin_m: 1.5        # m; features count on the road mask dilated by this
min_area_m2: 0.02           # m^2; smaller connected features are dropped as noise
