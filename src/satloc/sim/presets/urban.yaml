# urban: about 1.5 km of grid streets with intersections (turns at random), crosswalks,
# buildings and dense traffic.
seed: 5
roads:
  source: procedural
  procedural: {style: urban, extent_m: [900, 900]}
route: {length_m: 1500, speed_kph: {mean: 30, min: 15, max: 45}, rate_hz: 10, stops: 0.4}
traffic: {moving_per_km: 30, parked_per_km: 25}
scenery: {trees_per_km: 40, buildings_per_km: 60, poles_per_km: 40, bushes_per_km: 10}
markings: {density: 0.9}
terrain: {hill_amplitude_m: 1, hill_wavelength_m: 600}
camera: {preset: bumblebee2}
