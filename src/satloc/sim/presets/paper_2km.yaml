# paper_2km: the paper's drive. About 2 km of rural road with scarce on-road features
# (few markings), about 48 km/h on average at 10 Hz, moving cars. 1580 frames at 48 km/h
# make 2.1 km, so the route is 2100 m (1586 frames at 47.5 km/h with this seed). The
# speed target is higher than 48 because bends slow the car down.
seed: 2011
roads:
  source: procedural
  procedural: {style: rural, extent_m: [1600, 1600]}
route: {length_m: 2100, speed_kph: {mean: 55, min: 35, max: 66}, rate_hz: 10, stops: 0.0}
traffic: {moving_per_km: 8, parked_per_km: 4}
scenery: {trees_per_km: 80, buildings_per_km: 6, poles_per_km: 15, bushes_per_km: 40}
markings: {density: 0.15}
terrain: {hill_amplitude_m: 4, hill_wavelength_m: 500}
camera: {preset: bumblebee2}
