#!/usr/bin/python3
"""Compares a satloc_vo_replay trajectory with the camera ground truth of vo_frames.py.

    vo_check.py --frames FRAMES_DIR --traj TRAJ.tum [--json OUT.json]

Both are left-camera poses; the VO one is anchored at the true first pose. Prints the end
error (m and % of the distance), the path lengths, the median ratio of the per-frame step
lengths (scale) and the per-frame rotation errors (the drift of the heading)."""
import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'src'))


def poses(path):
    from satloc.tum import quaternion_to_matrix
    rows = np.loadtxt(path, comments='#', ndmin=2)
    T = np.tile(np.eye(4), (len(rows), 1, 1))
    T[:, :3, :3] = quaternion_to_matrix(rows[:, 4:8])
    T[:, :3, 3] = rows[:, 1:4]
    return rows[:, 0], T


def angle(R):
    return np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))


def compare(frames, traj):
    tg, G = poses(os.path.join(frames, 'ground_truth_camera.tum'))
    tv, V = poses(traj)
    n = min(len(tg), len(tv))
    if n < 2 or np.max(np.abs(tg[:n] - tv[:n])) > 1e-3:
        raise ValueError('%s and the ground truth do not share stamps' % traj)
    G, V = G[:n], V[:n]
    G = np.linalg.inv(G[0]) @ G
    V = np.linalg.inv(V[0]) @ V
    step_g = [np.linalg.inv(G[k]) @ G[k + 1] for k in range(n - 1)]
    step_v = [np.linalg.inv(V[k]) @ V[k + 1] for k in range(n - 1)]
    lg = np.array([np.linalg.norm(s[:3, 3]) for s in step_g])
    lv = np.array([np.linalg.norm(s[:3, 3]) for s in step_v])
    moving = lg > 0.1
    rot_err = np.array([angle(a[:3, :3].T @ b[:3, :3]) for a, b in zip(step_g, step_v)])
    # Yaw about the camera's y axis (down): the signed heading error per step.
    yaw = lambda s: np.degrees(np.arctan2(s[0, 2], s[2, 2]))
    yaw_err = np.array([yaw(b) - yaw(a) for a, b in zip(step_g, step_v)])
    dist = lg.sum()
    end = np.linalg.norm(V[-1][:3, 3] - G[-1][:3, 3])
    return {'frames': int(n), 'distance_m': float(dist), 'vo_length_m': float(lv.sum()),
            'end_error_m': float(end), 'end_error_pct': float(100 * end / dist),
            'scale_median': float(np.median(lv[moving] / lg[moving])),
            'scale_p10': float(np.percentile(lv[moving] / lg[moving], 10)),
            'scale_p90': float(np.percentile(lv[moving] / lg[moving], 90)),
            'rot_err_deg_median': float(np.median(rot_err)),
            'yaw_err_deg_sum': float(yaw_err.sum()),
            'yaw_err_deg_mean': float(yaw_err.mean()),
            'end_heading_err_deg': float(angle(G[-1][:3, :3].T @ V[-1][:3, :3]))}


def main(argv=None):
    parser = argparse.ArgumentParser(prog='vo_check', description=__doc__.split('\n')[0])
    parser.add_argument('--frames', required=True)
    parser.add_argument('--traj', required=True)
    parser.add_argument('--json')
    args = parser.parse_args(argv)
    try:
        r = compare(args.frames, args.traj)
    except (ValueError, OSError) as e:
        print('vo_check: error: %s' % e, file=sys.stderr)
        return 2
    print(' '.join('%s=%.4g' % (k, v) for k, v in r.items()))
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(r, f, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
