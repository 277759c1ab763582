# Reference world for `simulate --world`: every key with its default, unit and meaning.
# DESIGN §10 fixes the keys marked (§10); the others are satloc additions. Relative file
# paths resolve against this file's folder. Unknown keys and wrong types are errors.
seed: 1                          # (§10) drives every random choice (network, scenery, traffic, noise)
roads:
  source: procedural             # (§10) procedural | osm | geojson | trajectory
  file: null                     # (§10) .osm/.osm.pbf/.osm.bz2, .geojson, or KITTI 3x4 / TUM poses
  procedural: {style: rural, extent_m: [1500, 1500]}   # (§10) rural|village|urban|mixed; area (m)
  geo_origin: {lat: 40.52, lon: -74.46}   # (§10) WGS84 of the map origin (procedural, trajectory)
  lane_width_m: 3.5              # lane width (m) where the source gives no width
orthophoto: null                 # (§10) GeoTIFF (any GDAL raster) draped as the ground albedo
orthophoto_resolution_m: 0.15    # grid (m/px) the orthophoto is resampled to for draping
route:
  length_m: 2000                 # (§10) route length along the network (m); error if it does not fit
  speed_kph: {mean: 48, min: 25, max: 65}   # (§10) speed profile (km/h), slower in bends
  rate_hz: 10                    # (§10) camera frame rate (Hz)
  stops: 0.2                     # share of junctions (degree >= 3) where the car stops 2-5 s
  loops: 0                       # (issue 12) times the route comes back onto roads it drove before
traffic: {moving_per_km: 8, parked_per_km: 15}   # (§10) cars per km of route / of road
scenery:                         # (§10) solids per km of road, both sides
  trees_per_km: 80
  buildings_per_km: 10
  poles_per_km: 20               # lamp posts and signs
  bushes_per_km: 40
  guard_rails: true              # rails on the outside of rural bends (radius < 250 m)
markings: {density: 0.3}         # (§10) 0 = bare rural road, 1 = fully marked urban street
terrain: {hill_amplitude_m: 4, hill_wavelength_m: 500}   # (§10) smooth hills (m); 0 = flat
camera: {preset: bumblebee2}     # (§10) bumblebee2 | kitti | wide640 | hd720, or {width, height, fx, fy, cx, cy (px), baseline_m,
                                 #   height_m (above ground), pitch_deg (down positive)}
sensor:
  noise_sigma: 1.2               # read noise (8-bit DN)
  vignetting: 0.25               # brightness loss at the corners (fraction)
  exposure_variation: 0.08       # slow exposure changes (relative standard deviation)
  supersample: 1                 # samples per pixel side (1 = analytic texture pre-filter only)
  exposure_ms: 2.0               # (issue 12) shutter time (ms): motion blur of the car's motion
  raw_distortion: [-0.28, 0.11, 0.0004, -0.0003, -0.02]   # plumb_bob k1 k2 p1 p2 k3 for --raw
vehicle:
  lateral_wander_m: 0.15         # standard deviation of the lane-keeping wander (m)
  pitch_noise_deg: 0.3           # suspension pitch noise (deg), plus terrain and braking
  roll_noise_deg: 0.2            # suspension roll noise (deg), plus terrain
  min_turn_radius_m: 5.0         # (issue 12) tightest turn the car can make (m)
  max_yaw_rate_deg_s: 45.0       # largest yaw rate of the drive (deg/s, over any 0.5 s)
  max_lateral_acc_mps2: 3.0      # largest lateral acceleration (m/s^2, over any 0.5 s)
  max_accel_mps2: 2.5            # largest forward acceleration (m/s^2)
  max_decel_mps2: 4.0            # largest braking (m/s^2)
lighting:                        # (issue 12) the sun during the drive
  sun_elevation_deg: 50.0        # above the horizon (deg, 0-90]
  sun_azimuth_deg: null          # compass bearing of the sun (deg, clockwise from north); null: from the seed
  ambient: 0.42                  # sky light on an upward face, relative to the sun's 0.78
  shadows: true                  # solids cast shadows on the ground and on each other
satellite:
  resolution_m: 0.25             # (§10) m/px of satellite.png and road.png
  blur_px: 1.0                   # (§10) Gaussian blur sigma (px)
  misregistration_m: 0.5         # (§10) largest shift of the image against its georeference (m)
  jpeg_quality: 80               # (§10) JPEG compression of the capture (1-100)
  appearance_shift: 0.3          # (§10) colour, brightness and contrast change (0 = none)
  margin_m: 60                   # map extent beyond the route's bounding box (m)
  patches: false                 # also write satellite_patches/ (640x640, unknown offsets)
  sun_elevation_deg: 65.0        # (issue 12) the sun of the capture (another time of day) (deg)
  sun_azimuth_deg: null          # (issue 12) its compass bearing (deg); null: 120 deg from the drive's
  changes:                       # (issue 12) what changed between the capture and the drive (shares 0-1)
    markings_repainted: 0.1      # markings painted elsewhere since the capture
    markings_missing: 0.05       # markings worn away or not yet painted at the capture
    patches: 0.05                # road resurfaced since the capture (darker or lighter asphalt)
    parked_moved: 0.4            # parked cars gone or elsewhere at the capture
gps: {enabled: false, rate_hz: 1, sigma_m: 5, outage_fraction: 0.0}   # (§10) gps/fix noise (m)
gt_disparity_every: 10           # ground-truth disparity of every Nth frame
