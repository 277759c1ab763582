#!/usr/bin/python3
"""Renders the simulator frames of a world for satloc_bench_topview, with their truth.

    topview_sim_frames.py --world WORLD.yaml --out DIR [--frames N]

DIR gets camera.yaml (the rectified left camera, the baseline and base_link -> left optical),
poses.txt (per frame: index, then base_link in map as 16 numbers, row-major),
NNNN_left.png / NNNN_right.png (BGR), and the truth: truth.png, the orthographic render of
the scene (the ground albedo under the same sun, seen from straight above, no registration
error) in grey at 0.25 m per pixel, row 0 north, with truth.yaml giving its lower-left
corner in map and its resolution.
"""
import argparse
import os
import sys

import numpy as np

PROG = 'topview_sim_frames'
TRUTH_RESOLUTION = 0.25
TRUTH_MARGIN_M = 60.0


def write_truth(w, out):
    import cv2
    xy = np.array([T[:2, 3] for T in w.poses])
    lo = np.floor((xy.min(0) - TRUTH_MARGIN_M) / TRUTH_RESOLUTION) * TRUTH_RESOLUTION
    hi = np.ceil((xy.max(0) + TRUTH_MARGIN_M) / TRUTH_RESOLUTION) * TRUTH_RESOLUTION
    size = np.round((hi - lo) / TRUTH_RESOLUTION).astype(int)
    rgb, _, _ = w.scene.render_ortho(np.zeros((0, 14)), float(lo[0]), float(lo[1]), int(size[0]), int(size[1]),
                                     TRUTH_RESOLUTION, 2)
    srgb = np.clip(255.0 * np.clip(np.asarray(rgb) * 1.35, 0, 1) ** (1 / 2.2), 0, 255).astype(np.uint8)
    cv2.imwrite(os.path.join(out, 'truth.png'), cv2.cvtColor(srgb, cv2.COLOR_RGB2GRAY))
    with open(os.path.join(out, 'truth.yaml'), 'w') as f:
        f.write('origin: [%.4f, %.4f]   # map x, y of the lower-left corner (m)\nresolution: %g\n'
                % (lo[0], lo[1], TRUTH_RESOLUTION))


def write_frames(world_path, out, max_frames):
    import cv2
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    from satloc.sim.simulate import render_pair
    w = World(load_world(path=world_path))
    w.exposure = np.ones(len(w.poses))
    os.makedirs(out, exist_ok=True)
    cam = w.world['camera']
    with open(os.path.join(out, 'camera.yaml'), 'w') as f:
        f.write('fx: %r\nfy: %r\ncx: %r\ncy: %r\nbaseline_m: %r\n' % (cam['fx'], cam['fy'], cam['cx'], cam['cy'],
                                                                      cam['baseline_m']))
        f.write('base_T_left: [%s]\n' % ', '.join('%.9g' % v for v in w.mount_left.ravel()))
    n = min(len(w.poses), max_frames)
    with open(os.path.join(out, 'poses.txt'), 'w') as f:
        f.write('# frame, base_link in map (4x4 row-major)\n')
        for k in range(n):
            left, right, _, _ = render_pair(w, k)
            cv2.imwrite(os.path.join(out, '%04d_left.png' % k), left[:, :, ::-1])
            cv2.imwrite(os.path.join(out, '%04d_right.png' % k), right[:, :, ::-1])
            f.write('%d %s\n' % (k, ' '.join('%.9g' % v for v in w.poses[k].ravel())))
    write_truth(w, out)
    return n


def main(argv=None):
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('--world', required=True, help='a world description (DESIGN §10)')
    parser.add_argument('--out', required=True, help='the frames folder to write')
    parser.add_argument('--frames', type=int, default=100, help='at most this many frames (default 100)')
    args = parser.parse_args(argv)
    try:
        n = write_frames(args.world, args.out, args.frames)
    except (OSError, ValueError) as e:
        print('%s: error: %s' % (PROG, e), file=sys.stderr)
        return 2
    except Exception as e:  # the world's own errors (satloc.sim.config.WorldError)
        print('%s: error: %s: %s' % (PROG, args.world, e), file=sys.stderr)
        return 2
    print('%s: %d frames -> %s' % (PROG, n, args.out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
