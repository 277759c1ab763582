#!/usr/bin/python3
"""Judges the matches of chosen frames against the ground truth, with a PNG per frame.

    vo_matches.py --frames FRAMES_DIR --dump DUMP_DIR --out OUT_DIR FRAME...

FRAMES_DIR comes from vo_frames.py, DUMP_DIR from satloc_vo_replay --dump-matches. For each
frame: how many matches and inliers the true camera increment explains (left and right
reprojection within 2 px), the prediction, the fit and the truth; OUT_DIR/matches_N.png
draws the flow on left(t): green inlier and true, red inlier but false, blue true outlier,
grey false outlier."""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import vo_check  # noqa: E402

COLOURS = {(1, 1): (0, 255, 0), (1, 0): (0, 0, 255), (0, 1): (255, 128, 0), (0, 0): (128, 128, 128)}


def read_dump(path):
    lines = open(path).read().split('\n')
    rt = []
    for line in lines[1:3]:
        T = np.eye(4)
        T[:3] = np.array(line.split()[1:], float).reshape(3, 4)
        rt.append(T)
    rows = [line for line in lines[3:] if line.strip()]
    return rt[0], rt[1], np.array([r.split() for r in rows], float).reshape(-1, 9)


def reprojection_error(cam, M, T):
    fx, fy, cx, cy, b = (cam[k] for k in ('fx', 'fy', 'cx', 'cy', 'baseline'))
    z = fx * b / (M[:, 0] - M[:, 2])
    X = np.stack([(M[:, 0] - cx) * z / fx, (0.5 * (M[:, 1] + M[:, 3]) - cy) * z / fy, z], 1)
    Ti = np.linalg.inv(T)
    P = X @ Ti[:3, :3].T + Ti[:3, 3]
    u, v, ur = fx * P[:, 0] / P[:, 2] + cx, fy * P[:, 1] / P[:, 2] + cy, fx * (P[:, 0] - b) / P[:, 2] + cx
    return np.sqrt((u - M[:, 4]) ** 2 + (v - M[:, 5]) ** 2 + (ur - M[:, 6]) ** 2), z


def main(argv=None):
    import cv2
    import yaml
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--frames', required=True)
    ap.add_argument('--dump', required=True)
    ap.add_argument('--out', required=True)
    ap.add_argument('frame', type=int, nargs='+')
    a = ap.parse_args(argv)
    cam = yaml.safe_load(open(os.path.join(a.frames, 'camera.yaml')))
    _, G = vo_check.poses(os.path.join(a.frames, 'ground_truth_camera.tum'))
    index = [int(line.split()[0]) for line in open(os.path.join(a.frames, 'frames.txt'))]
    os.makedirs(a.out, exist_ok=True)
    for f in a.frame:
        k = index.index(f)
        pred, fit, M = read_dump(os.path.join(a.dump, '%06d_matches.txt' % f))
        truth = np.linalg.inv(G[k - 1]) @ G[k]
        err, depth = reprojection_error(cam, M, truth)
        true, inl = err < 2.0, M[:, 8] > 0
        print('frame %d: %d matches, %d inliers, %d true (%d of the inliers); median depth %.1f m; '
              'prediction off by %.2f deg; fit t=%s, truth t=%s' % (
                  f, len(M), inl.sum(), true.sum(), (true & inl).sum(), np.median(depth) if len(M) else -1,
                  vo_check.angle((np.linalg.inv(pred) @ truth)[:3, :3]),
                  np.round(fit[:3, 3], 3), np.round(truth[:3, 3], 3)))
        im = cv2.cvtColor(cv2.imread(os.path.join(a.frames, '%06d_left.png' % f), 0), cv2.COLOR_GRAY2BGR)
        for m, t, i in zip(M, true, inl):
            c = COLOURS[(int(i), int(t))]
            cv2.line(im, (int(m[0]), int(m[1])), (int(m[4]), int(m[5])), c, 1)
            cv2.circle(im, (int(m[4]), int(m[5])), 3, c, -1)
        cv2.imwrite(os.path.join(a.out, 'matches_%d.png' % f), im)
    return 0


if __name__ == '__main__':
    sys.exit(main())
