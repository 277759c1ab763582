# bench/vo.sh's traffic pair (DESIGN §9 traffic_ratio), drive without traffic: the same
# world as traffic_on.yaml (ci_small's road, seed and scenery) with no moving car. The
# parked cars stay: they are static scenery, drawn from the same random stream as the
# trees and buildings, so removing them would change the whole scenery.
seed: 7
roads:
  source: procedural
  procedural: {style: village, extent_m: [800, 800]}
route: {length_m: 300, speed_kph: {mean: 60, min: 45, max: 70}, rate_hz: 10, stops: 0.0}
traffic: {moving_per_km: 0, parked_per_km: 25}
scenery: {trees_per_km: 80, buildings_per_km: 25, poles_per_km: 25, bushes_per_km: 40}
markings: {density: 0.6}
terrain: {hill_amplitude_m: 1.5, hill_wavelength_m: 400}
sensor: {supersample: 2}
camera: {width: 512, height: 384, fx: 408.5, fy: 408.5, cx: 255.5, cy: 191.5,
         baseline_m: 0.12, height_m: 1.7, pitch_deg: 0.0}
satellite: {resolution_m: 0.25, blur_px: 1.0, misregistration_m: 0.5, jpeg_quality: 80,
            appearance_shift: 0.3, margin_m: 40}
