# bench/topview.sh, "hilly": the road of topview_flat.yaml on hills of 4 m amplitude and
# 300 m wavelength (the ground bends away from the vehicle's tangent plane by up to 0.35 m
# over 20 m), with the same camera. No moving traffic: the truth (an orthographic render
# of the same scene) cannot hold cars that move.
seed: 11
roads:
  source: procedural
  procedural: {style: rural, extent_m: [800, 800]}
route: {length_m: 150, speed_kph: {mean: 48, min: 40, max: 55}, rate_hz: 10, stops: 0.0}
traffic: {moving_per_km: 0, parked_per_km: 10}
markings: {density: 0.8}
terrain: {hill_amplitude_m: 4.0, hill_wavelength_m: 300}
camera: {preset: bumblebee2}
