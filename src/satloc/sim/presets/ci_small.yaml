# ci_small: the integration tests' drive. About 300 m of a village road at 512x384
# (the BumbleBee2 optics scaled by 1/2), about 200 frames at 10 Hz, with traffic.
# It is the controlled world of the node and chain tests: cast shadows, motion blur and
# the satellite capture's changes are off, so that a failing test means the chain broke,
# not that the world got harder. With them on, pf_online's max error on this 20 s drive
# ranged from 1 m to 7.3 m as each was switched (a jump along the road to shifted
# dashes, for one), more than the tests' bounds allow; the harsh worlds are judged by
# test_worlds_regression and make bench BENCH=worlds instead.
seed: 7
roads:
  source: procedural
  procedural: {style: village, extent_m: [800, 800]}
route: {length_m: 300, speed_kph: {mean: 60, min: 45, max: 70}, rate_hz: 10, stops: 0.0}
traffic: {moving_per_km: 25, parked_per_km: 15}
scenery: {trees_per_km: 80, buildings_per_km: 25, poles_per_km: 25, bushes_per_km: 40}
markings: {density: 0.6}
terrain: {hill_amplitude_m: 1.5, hill_wavelength_m: 400}
# 2x2 samples per pixel: with one sample, object outlines (tree crowns, poles, buildings
# against the sky) are aliased to whole pixels, so corners on them jump in pixel steps and
# their disparity is quantized; at this half resolution that biased the VO scale by -2.5 %
# and its heading by 5 degrees over the drive (9.2 % end error; 1.3 % with 2x2 samples).
sensor: {supersample: 2, exposure_ms: 0.0}
camera: {width: 512, height: 384, fx: 408.5, fy: 408.5, cx: 255.5, cy: 191.5,
         baseline_m: 0.12, height_m: 1.7, pitch_deg: 0.0}
satellite: {resolution_m: 0.25, blur_px: 1.0, misregistration_m: 0.5, jpeg_quality: 80,
            appearance_shift: 0.3, margin_m: 40,
            changes: {markings_repainted: 0.0, markings_missing: 0.0, patches: 0.0, parked_moved: 0.0}}
lighting: {shadows: false}
