# paper_2km: the paper's drive. About 2 km of rural road with scarce on-road features
# (few markings), about 48 km/h on average at 10 Hz (about 1500-1600 frames), moving cars.
# The speed target is higher than 48 because bends slow the car down.
seed: 2011
roads:
  source: procedural
  procedural: {style: rural, extent_m: [1600, 1600]}
route: {length_m: 2000, speed_kph: {mean: 54, min: 35, max: 66}, rate_hz: 10, stops: 0.0}
traffic: {moving_per_km: 8, parked_per_km: 4}
scenery: {trees_per_km: 80, buildings_per_km: 6, poles_per_km: 15, bushes_per_km: 40}
markings: {density: 0.15}
terrain: {hill_amplitude_m: 4, hill_wavelength_m: 500}
camera: {preset: bumblebee2}
