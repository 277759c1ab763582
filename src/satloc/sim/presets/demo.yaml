# demo: about 1 km of rural road through a village, BumbleBee2 camera (1024x768), with
# moving and parked cars. The drive of `make demo`.
seed: 11
roads:
  source: procedural
  procedural: {style: mixed, extent_m: [1400, 1400]}
route: {length_m: 1000, speed_kph: {mean: 45, min: 25, max: 60}, rate_hz: 10, stops: 0.3}
traffic: {moving_per_km: 10, parked_per_km: 15}
scenery: {trees_per_km: 90, buildings_per_km: 15, poles_per_km: 20, bushes_per_km: 40}
markings: {density: 0.5}
terrain: {hill_amplitude_m: 3, hill_wavelength_m: 500}
camera: {preset: bumblebee2}
