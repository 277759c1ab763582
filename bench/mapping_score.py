#!/usr/bin/python3
"""Scores a build_map run for mapping.json (DESIGN §9).

  mapping_score.py --dataset DATASET --run RUN_DIR --out results/bench/mapping.json [--block NAME]

Takes size_ratio_pct, occupied_kept_pct, overlay_dynamic_pct, peak_rss_mb and ms_median
from RUN_DIR/build_map.json, and computes ground_rms_m: the RMS height of the merged road
points above the simulator's true ground surface (the world's terrain, rebuilt from
DATASET/world.yaml). The road points are, in each cell on the bundle's road mask within
ROAD_HALF_WIDTH_M of the driven path (the trajectory used: the road driven on), the cluster
with the most points: the surface, seen by every frame that passed, where a car that
passed or a sign above makes a lighter cluster.

Cells whose road surface the cameras cannot see are not road points: those under the
footprint of a static object of the world (a parked car half on the road, a pole, a trunk;
FOOTPRINT_MARGIN_M around it for stereo's fattened edges) hold the object's clusters
only. They are left out of ground_rms_m and counted; mapping_detail.json gives the RMS
with them (rms_with_covered_cells_m), for the lowest cluster per cell, and for the road
mask at any distance, and (with build_map --support) the RMS broken down by the road clusters'
support: nearest range, frames, moving-object label. With --block NAME the figures go into OUT under that key (e.g. the
smoothed PF trajectory's run beside the ground truth's), the other blocks kept.
"""
import argparse
import json
import os
import sys

import cv2
import numpy as np
import yaml

HERE = os.path.dirname(os.path.realpath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'src'))

PLY_DTYPE = np.dtype([('x', '<f4'), ('y', '<f4'), ('z', '<f4'), ('red', 'u1'), ('green', 'u1'), ('blue', 'u1'),
                      ('count', '<u4')])


def read_ply(path):
    with open(path, 'rb') as f:
        while f.readline().strip() != b'end_header':
            pass
        return np.fromfile(f, dtype=PLY_DTYPE)


ROAD_HALF_WIDTH_M = 5.0
FOOTPRINT_MARGIN_M = 0.25
# Primitive shapes and materials of satloc.sim.scenery.
BOX, CYL, ELL = 0, 1, 2
LEAVES = 1


def covered_by_statics(xy, statics):
    """True where (x, y) lies under the footprint of a static object (canopies excepted:
    the road under a tree's crown is seen from the car), with FOOTPRINT_MARGIN_M."""
    from scipy.spatial import cKDTree
    covered = np.zeros(len(xy), bool)
    if len(xy) == 0 or len(statics) == 0:
        return covered
    tree = cKDTree(xy)
    for row in statics:
        shape, cx, cy, _, yaw, hx, hy = row[:7]
        if int(row[11]) == LEAVES:
            continue
        reach = float(np.hypot(hx, hy)) + FOOTPRINT_MARGIN_M
        idx = np.array(tree.query_ball_point([cx, cy], reach), dtype=np.int64)
        if len(idx) == 0:
            continue
        d = xy[idx] - [cx, cy]
        c, s = np.cos(yaw), np.sin(yaw)
        u, v = d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c
        m = FOOTPRINT_MARGIN_M
        if int(shape) == BOX:
            inside = (np.abs(u) <= hx + m) & (np.abs(v) <= hy + m)
        else:
            inside = (u / (hx + m)) ** 2 + (v / (hy + m)) ** 2 <= 1.0
        covered[idx[inside]] = True
    return covered


def road_surface(points, bundle_dir, cell, path_xy=None, pick='heaviest'):
    """One cluster (the heaviest or the lowest) of each x-y cell on the road mask, and within
    ROAD_HALF_WIDTH_M of `path_xy` if given: their indices in `points`."""
    meta = yaml.safe_load(open(os.path.join(bundle_dir, 'map.yaml')))
    road = cv2.imread(os.path.join(bundle_dir, meta['road']), cv2.IMREAD_GRAYSCALE)
    is_road = road > 127 if meta.get('road_negate') else road < 128
    res, (x0, y0) = float(meta['resolution']), meta['origin'][:2]
    col = np.floor((points['x'] - x0) / res).astype(np.int64)
    row = road.shape[0] - 1 - np.floor((points['y'] - y0) / res).astype(np.int64)
    inside = (col >= 0) & (col < road.shape[1]) & (row >= 0) & (row < road.shape[0])
    on_road = np.zeros(len(points), bool)
    on_road[inside] = is_road[row[inside], col[inside]]
    if path_xy is not None:
        from scipy.spatial import cKDTree
        distance, _ = cKDTree(path_xy).query(np.c_[points['x'], points['y']], distance_upper_bound=ROAD_HALF_WIDTH_M)
        on_road &= distance < ROAD_HALF_WIDTH_M
    index = np.flatnonzero(on_road)
    p = points[index]
    key = np.floor(p['x'] / cell).astype(np.int64) * 100_000_000 + np.floor(p['y'] / cell).astype(np.int64)
    order = np.lexsort((-p['count'].astype(np.int64) if pick == 'heaviest' else p['z'], key))
    first = np.r_[True, key[order][1:] != key[order][:-1]]
    return index[order[first]]


def breakdown(err, values, edges, names):
    """RMS, cells and share of the squared error of `err` in the bins of `values`."""
    total = float(np.sum(err ** 2)) or 1.0
    out = {}
    for name, lo, hi in zip(names, edges[:-1], edges[1:]):
        m = (values >= lo) & (values < hi)
        if np.any(m):
            out[name] = {'cells': int(np.sum(m)), 'rms_m': float(np.sqrt(np.mean(err[m] ** 2))),
                         'bias_m': float(np.mean(err[m])), 'sq_error_share_pct': 100.0 * float(np.sum(err[m] ** 2)) / total}
    return out


def support_breakdown(err, support):
    """The ground error by the road clusters' support (build_map --support): the range of
    their nearest measurement, the frames that saw them, and whether a moving object's point
    (label 2) merged into them, on the labelled frames."""
    inf = np.inf
    rng = support[:, 1] * 0.25
    return {'by_nearest_range_m': breakdown(err, rng, [0, 5, 7.5, 10, 12.5, 15, 20, 25, 30, inf],
                                            ['<5', '5-7.5', '7.5-10', '10-12.5', '12.5-15', '15-20', '20-25', '25-30', '>=30']),
            'by_frames': breakdown(err, support[:, 0], [1, 2, 3, 5, 10, 20, inf], ['1', '2', '3-4', '5-9', '10-19', '>=20']),
            'by_label': breakdown(err, (support[:, 2] >> 2) & 1, [0, 1, 2], ['no moving-object point', 'a moving-object point']),
            'by_error_m': breakdown(err, np.abs(err), [0, 0.05, 0.1, 0.2, 0.5, inf], ['<0.05', '0.05-0.1', '0.1-0.2',
                                                                                     '0.2-0.5', '>=0.5'])}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--dataset', required=True)
    ap.add_argument('--run', required=True, help='the OUT folder of build_map')
    ap.add_argument('--out', required=True)
    ap.add_argument('--block', help='write the figures under this key of OUT, keeping its other keys')
    a = ap.parse_args()
    stats = json.load(open(os.path.join(a.run, 'build_map.json')))
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    world = World(load_world(path=os.path.join(a.dataset, 'world.yaml')))
    from satloc.tum import read_tum
    traj = read_tum(stats['trajectory'])
    used = (traj.stamps >= stats['first_stamp'] - 0.05) & (traj.stamps <= stats['last_stamp'] + 0.05)
    path_xy = traj.positions[used, :2]  # the path of the frames used
    points = read_ply(os.path.join(a.run, 'cloud.ply'))
    bundle, cell = os.path.join(a.dataset, 'map'), stats['cell_size_m']

    def height_error(surface):
        return surface['z'] - world.height(surface['x'].astype(float), surface['y'].astype(float))

    def rms(e):
        return float(np.sqrt(np.mean(e ** 2)))

    surface_index = road_surface(points, bundle, cell, path_xy)
    surface = points[surface_index]
    err_all = height_error(surface)
    covered = covered_by_statics(np.c_[surface['x'], surface['y']].astype(float), world.statics)
    err = err_all[~covered]
    lowest = points[road_surface(points, bundle, cell, path_xy, 'lowest')]
    lowest_err = height_error(lowest)[~covered_by_statics(np.c_[lowest['x'], lowest['y']].astype(float), world.statics)]
    result = {'size_ratio_pct': stats['size_ratio_pct'], 'occupied_kept_pct': stats['occupied_kept_pct'],
              'ground_rms_m': rms(err),
              'overlay_dynamic_pct': stats['overlay']['dynamic_pct'], 'peak_rss_mb': stats['peak_rss_mb'],
              'ms_median': stats['ms_median'], 'cpu_ms_median': stats.get('cpu_ms_median'),
              'ply_size_ratio_pct': stats.get('ply_size_ratio_pct'), 'filters': stats.get('filters'),
              'trajectory': stats['trajectory']}
    detail = {'build_map': stats, 'ground': {
        'road_cells': int(len(err)), 'covered_cells': int(np.sum(covered)), 'bias_m': float(np.mean(err)),
        'median_abs_m': float(np.median(np.abs(err))), 'p95_abs_m': float(np.percentile(np.abs(err), 95)),
        'p99_abs_m': float(np.percentile(np.abs(err), 99)), 'within_10cm_pct': float(100 * np.mean(np.abs(err) < 0.1)),
        'road_half_width_m': ROAD_HALF_WIDTH_M, 'footprint_margin_m': FOOTPRINT_MARGIN_M,
        'rms_with_covered_cells_m': rms(err_all),
        'rms_covered_cells_m': rms(err_all[covered]) if np.any(covered) else None,
        'rms_lowest_cluster_m': rms(lowest_err),
        'rms_whole_road_mask_m': rms(height_error(points[road_surface(points, bundle, cell)]))}}
    support_path = os.path.join(a.run, 'cloud_support.bin')
    if os.path.isfile(support_path):
        support = np.fromfile(support_path, dtype=np.uint8).reshape(-1, 4)
        if len(support) == len(points):
            detail['ground']['support'] = support_breakdown(err, support[surface_index][~covered])
    if a.block:
        previous = json.load(open(a.out)) if os.path.isfile(a.out) else {}
        previous[a.block] = result
        result = previous
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump(result, f, indent=1)
    detail_name = 'mapping_detail%s.json' % ('_' + a.block if a.block else '')
    with open(os.path.join(os.path.dirname(os.path.abspath(a.out)), detail_name), 'w') as f:
        json.dump(detail, f, indent=1)
    print(json.dumps(result))


if __name__ == '__main__':
    main()
