#!/usr/bin/python3
"""Image-quality figures of the simulator (issue 3), on BumbleBee2 frames (1024x768):

  bench/sim_quality.py --out results/bench/sim_quality.json [--frames N] [--presets ...]

For each preset, N frames spread along its drive (the first and last 5 % left out) are
rendered with the BumbleBee2 camera (ci_small's own camera is 512x384, so it is replaced),
and for each frame:
- warp_err_dn: the right grey image sampled at u - d (d the ground-truth disparity of the
  left image, bilinear) against the left one, mean absolute difference in 8-bit DN over
  the road pixels (label road) whose match lies inside the right image; warp_err_1px_dn is
  the same with d + 1, the error of a disparity one pixel off, for scale;
- sgbm_road_density_pct: the share of those road pixels where OpenCV SGBM (3-way, 64
  disparities, 5 px blocks) gives a disparity, and sgbm_road_bad1_pct the share of them
  more than 1 px off the ground truth;
- orb: ORB keypoints on the left grey image (nfeatures 5000, so that the cap is not the
  answer).
Each figure is reported as the median and the worst frame of each preset.
"""
import argparse
import json
import os
import sys

_SRC = os.path.join(os.path.dirname(os.path.realpath(__file__)), '..', 'src')
if os.path.isdir(os.path.join(_SRC, 'satloc')):
    sys.path.insert(0, _SRC)

import cv2  # noqa: E402
import numpy as np  # noqa: E402


def frame_figures(left, right, depth, label, fx, baseline):
    gl = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY).astype(np.float32)
    gr = cv2.cvtColor(right, cv2.COLOR_RGB2GRAY).astype(np.float32)
    disp = np.where(depth > 0, fx * baseline / np.maximum(depth, 1e-6), 0.0).astype(np.float32)
    h, w = gl.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    road = (label == 1) & (depth > 0) & (u - disp - 1.0 >= 0)

    def warp_err(bias):
        warped = cv2.remap(gr, u - disp - bias, v, cv2.INTER_LINEAR)
        return float(np.mean(np.abs(warped[road] - gl[road])))
    sgbm = cv2.StereoSGBM_create(0, 64, 5, 8 * 25, 32 * 25, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    est = sgbm.compute(gl.astype(np.uint8), gr.astype(np.uint8)).astype(np.float32) / 16.0
    found = road & (est > 0)
    orb = cv2.ORB_create(nfeatures=5000).detect(gl.astype(np.uint8), None)
    return {'warp_err_dn': warp_err(0.0), 'warp_err_1px_dn': warp_err(1.0),
            'sgbm_road_density_pct': 100.0 * found.sum() / max(road.sum(), 1),
            'sgbm_road_bad1_pct': 100.0 * np.mean(np.abs(est[found] - disp[found]) > 1.0) if found.any() else 100.0,
            'orb': len(orb)}


def preset_figures(preset, frames):
    from satloc.sim.builder import World
    from satloc.sim.config import CAMERA_PRESETS, load_world
    from satloc.sim.simulate import render_pair
    world = load_world(preset=preset)
    world['camera'] = dict(CAMERA_PRESETS['bumblebee2'])
    w = World(world)
    n = len(w.poses)
    w.exposure = np.ones(n)
    rows = []
    for k in np.linspace(0.05 * n, 0.95 * n, frames).astype(int):
        left, right, depth, label = render_pair(w, int(k))
        rows.append(dict(frame_figures(left, right, depth, label, world['camera']['fx'],
                                       world['camera']['baseline_m']), frame=int(k)))
    worst = {'warp_err_dn': max, 'warp_err_1px_dn': min, 'sgbm_road_density_pct': min,
             'sgbm_road_bad1_pct': max, 'orb': min}
    out = {'frames': [r['frame'] for r in rows]}
    for key, pick in worst.items():
        values = [r[key] for r in rows]
        out[key] = {'median': round(float(np.median(values)), 2), 'worst': round(float(pick(values)), 2)}
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--out', required=True)
    p.add_argument('--frames', type=int, default=8)
    p.add_argument('--presets', nargs='+', default=['paper_2km', 'demo', 'urban', 'ci_small'])
    args = p.parse_args()
    result = {}
    for preset in args.presets:
        result[preset] = preset_figures(preset, args.frames)
        r = result[preset]
        print('%-9s warp %.2f DN (1 px off %.2f), SGBM road density %.1f %% (worst %.1f, %.1f %% > 1 px), '
              'ORB %d (worst %d)' % (preset, r['warp_err_dn']['median'], r['warp_err_1px_dn']['median'],
                                     r['sgbm_road_density_pct']['median'], r['sgbm_road_density_pct']['worst'],
                                     r['sgbm_road_bad1_pct']['median'], r['orb']['median'], r['orb']['worst']))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(result, f, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
