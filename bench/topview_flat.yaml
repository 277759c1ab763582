# bench/topview.sh, "flat": a rural road on level ground, the paper's BumbleBee2 camera
# (1024x768, f = 817 px, B = 0.12 m, 1.7 m high). No moving traffic: the truth (an
# orthographic render of the same scene) cannot hold cars that move.
seed: 11
roads:
  source: procedural
  procedural: {style: rural, extent_m: [800, 800]}
route: {length_m: 150, speed_kph: {mean: 48, min: 40, max: 55}, rate_hz: 10, stops: 0.0}
traffic: {moving_per_km: 0, parked_per_km: 10}
markings: {density: 0.8}
terrain: {hill_amplitude_m: 0.0, hill_wavelength_m: 300}
camera: {preset: bumblebee2}
