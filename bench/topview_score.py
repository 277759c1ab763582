#!/usr/bin/python3
"""Scores the top views of satloc_bench_topview against the truth (the topview.json of DESIGN §9).

    topview_score.py --case NAME=DIR [--case NAME=DIR ...] --out topview.json [--warmup K]

DIR is a frames folder of topview_sim_frames.py after satloc_bench_topview has run on it.
For each frame from the K-th on (the accumulation is full), the truth is sampled on the
view's cells at the true pose (x, y, yaw), as the particle filter places a view on the map.
- align_err_px: the length of the shift (cells, sub-cell by a parabola through the peak)
  that maximizes the normalized cross-correlation between the view's grey and the truth,
  over the known cells 0-30 m ahead and within 6 m of the vehicle's axis; median over frames.
- coverage_pct: the share of known cells 0-20 m ahead and within 4 m of the axis (a two-lane
  road); median over frames.
- pointcloud_vo: the point-cloud view accumulated with the visual odometry's poses instead of
  the true ones (the other views use the true relative poses, to measure the top view alone).
- ms_median: the median time per frame of the point-cloud top view (frame cells, the K-frame
  accumulation and the features), stereo matching excluded.
"""
import argparse
import json
import os
import sys

import numpy as np

PROG = 'topview_score'
SEARCH = 8           # cells searched each way
ALIGN_BOX = (0.0, 30.0, 6.0)     # x from, x to, |y| below (m)
COVER_BOX = (0.0, 20.0, 4.0)


def load_truth(folder):
    import cv2
    import yaml
    with open(os.path.join(folder, 'truth.yaml')) as f:
        meta = yaml.safe_load(f)
    img = cv2.imread(os.path.join(folder, 'truth.png'), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ValueError('no truth.png in %s' % folder)
    return img.astype(np.float32), float(meta['origin'][0]), float(meta['origin'][1]), float(meta['resolution'])


def read_poses(folder):
    poses = {}
    with open(os.path.join(folder, 'poses.txt')) as f:
        for line in f:
            if line.strip() and not line.startswith('#'):
                v = line.split()
                poses[int(v[0])] = np.array(v[1:], float).reshape(4, 4)
    return poses


def cell_grid(params, shape, pad):
    """base_link x, y of the view's cell centres, padded by `pad` cells on every side
    (row 0 = the largest y, as the view images)."""
    rows, cols = shape
    res = params['resolution']
    x0 = -round(params['behind_m'] / res) * res
    y0 = -(rows // 2) * res
    c = np.arange(-pad, cols + pad)
    r = np.arange(-pad, rows + pad)
    x = x0 + (c + 0.5) * res
    y = y0 + (rows - r - 0.5) * res
    return np.meshgrid(x, y)


def truth_in_view(truth, T, x, y):
    import cv2
    img, tx0, ty0, tres = truth
    yaw = np.arctan2(T[1, 0], T[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    mx, my = T[0, 3] + c * x - s * y, T[1, 3] + s * x + c * y
    col = (mx - tx0) / tres - 0.5
    row = img.shape[0] - (my - ty0) / tres - 0.5
    return cv2.remap(img, col.astype(np.float32), row.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)


def ncc(a, b):
    a, b = a - a.mean(), b - b.mean()
    return float((a * b).sum() / max(np.sqrt((a * a).sum() * (b * b).sum()), 1e-12))


def peak_offset(scores):
    """Sub-cell (dx, dy) of the maximum of a (2S+1)^2 score table."""
    iy, ix = np.unravel_index(np.nanargmax(scores), scores.shape)

    def refine(v, i):
        if 0 < i < len(v) - 1 and np.all(np.isfinite(v[i - 1:i + 2])):
            den = v[i - 1] - 2 * v[i] + v[i + 1]
            if den < 0:
                return i + 0.5 * (v[i - 1] - v[i + 1]) / den
        return float(i)
    return refine(scores[iy, :], ix) - SEARCH, refine(scores[:, ix], iy) - SEARCH


def align_error(grey, known, truth_padded, x, y):
    box = known & (x >= ALIGN_BOX[0]) & (x <= ALIGN_BOX[1]) & (np.abs(y) <= ALIGN_BOX[2])
    if box.sum() < 100:
        return np.nan
    g = grey[box].astype(np.float64)
    rows, cols = grey.shape
    scores = np.full((2 * SEARCH + 1, 2 * SEARCH + 1), np.nan)
    for dy in range(-SEARCH, SEARCH + 1):
        for dx in range(-SEARCH, SEARCH + 1):
            t = truth_padded[SEARCH + dy:SEARCH + dy + rows, SEARCH + dx:SEARCH + dx + cols][box]
            ok = np.isfinite(t)
            if ok.mean() > 0.95:
                scores[dy + SEARCH, dx + SEARCH] = ncc(g[ok], t[ok].astype(np.float64))
    if not np.any(np.isfinite(scores)):
        return np.nan
    dx, dy = peak_offset(scores)
    return float(np.hypot(dx, dy))


def score_case(folder, params, warmup):
    import cv2
    truth = load_truth(folder)
    poses = read_poses(folder)
    views = os.path.join(folder, 'views')
    out = {kind: {'align': [], 'cover': []} for kind in ('pc', 'hg', 'vo')}
    for k in sorted(poses)[warmup - 1:]:
        for kind in ('pc', 'hg', 'vo'):
            grey = cv2.imread(os.path.join(views, '%04d_%s_grey.png' % (k, kind)), cv2.IMREAD_GRAYSCALE)
            known = cv2.imread(os.path.join(views, '%04d_%s_known.png' % (k, kind)), cv2.IMREAD_GRAYSCALE)
            if grey is None or known is None:
                raise ValueError('%s: no %s view of frame %d (run satloc_bench_topview first)' % (views, kind, k))
            known = known > 0
            xp, yp = cell_grid(params, grey.shape, SEARCH)
            x, y = xp[SEARCH:-SEARCH, SEARCH:-SEARCH], yp[SEARCH:-SEARCH, SEARCH:-SEARCH]
            out[kind]['align'].append(align_error(grey, known, truth_in_view(truth, poses[k], xp, yp), x, y))
            ahead = (x >= COVER_BOX[0]) & (x <= COVER_BOX[1]) & (np.abs(y) <= COVER_BOX[2])
            out[kind]['cover'].append(100.0 * float(known[ahead].mean()))
    times = np.loadtxt(os.path.join(views, 'times.txt'), ndmin=2)
    med = lambda v: round(float(np.nanmedian(v)), 3)  # noqa: E731
    return {'pointcloud': {'align_err_px': med(out['pc']['align']), 'coverage_pct': med(out['pc']['cover']),
                           'ms_median': med(times[:, 1])},
            'homography': {'align_err_px': med(out['hg']['align']), 'coverage_pct': med(out['hg']['cover'])},
            'pointcloud_vo': {'align_err_px': med(out['vo']['align']), 'coverage_pct': med(out['vo']['cover'])},
            'frames': len(out['pc']['align'])}


def main(argv=None):
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('--case', action='append', required=True, help='NAME=DIR, e.g. flat=data/bench/topview/flat')
    parser.add_argument('--config', required=True, help='config/topview_builder.yaml (the grid the views use)')
    parser.add_argument('--out', required=True, help='the JSON to write')
    args = parser.parse_args(argv)
    try:
        import yaml
        with open(args.config) as f:
            cfg = yaml.safe_load(f)
        params = {k: float(cfg[k]) for k in ('resolution', 'behind_m')}
        warmup = int(cfg['frames'])
        result, frames = {}, {}
        for case in args.case:
            name, _, folder = case.partition('=')
            if not folder:
                raise ValueError('--case %r is not NAME=DIR' % case)
            result[name] = score_case(folder, params, warmup)
            frames[name] = result[name].pop('frames')
    except (OSError, ValueError, KeyError) as e:
        print('%s: error: %s' % (PROG, e), file=sys.stderr)
        return 2
    result['required'] = required(result)
    result['setup'] = {'frames_scored': frames, 'accumulated_frames': warmup, 'resolution_m': params['resolution'],
                       'poses': 'ground truth (pointcloud_vo: the VO core)', 'stereo': 'MR-SGBM, config/stereo_depth.yaml defaults'}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(result, f, indent=1)
    print(json.dumps(result, indent=1))
    return 0


def required(r):
    """The issue's required figures, each as (value, met)."""
    checks = {}
    if 'flat' in r:
        checks['flat_align_err_px_le_1'] = r['flat']['pointcloud']['align_err_px'] <= 1.0
    if 'hilly' in r:
        h = r['hilly']
        checks['hilly_pointcloud_le_half_homography'] = (h['pointcloud']['align_err_px']
                                                         <= 0.5 * h['homography']['align_err_px'])
    checks['coverage_pct_ge_90'] = all(v['pointcloud']['coverage_pct'] >= 90 for v in r.values())
    checks['ms_median_le_10'] = all(v['pointcloud']['ms_median'] <= 10 for v in r.values())
    return checks


if __name__ == '__main__':
    sys.exit(main())
