#!/usr/bin/python3
"""Scores a build_map run for mapping.json (DESIGN §9).

  mapping_score.py --dataset DATASET --run RUN_DIR --out results/bench/mapping.json

Takes size_ratio_pct, occupied_kept_pct, overlay_dynamic_pct, peak_rss_mb and ms_median
from RUN_DIR/build_map.json, and computes ground_rms_m: the RMS height of the merged road
points above the simulator's true ground surface (the world's terrain, rebuilt from
DATASET/world.yaml). The road points are, in each cell on the bundle's road mask within
ROAD_HALF_WIDTH_M of the driven path (the trajectory used: the road driven on), the cluster
with the most points: the surface, seen by every frame that passed, where a car that
passed or a sign above makes a lighter cluster. mapping_detail.json beside OUT also gives
the figures for the lowest cluster per cell and for the road mask at any distance.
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


def road_surface(points, bundle_dir, cell, path_xy=None, pick='heaviest'):
    """One cluster (the heaviest or the lowest) of each x-y cell on the road mask, and within
    ROAD_HALF_WIDTH_M of `path_xy` if given."""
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
    p = points[on_road]
    key = np.floor(p['x'] / cell).astype(np.int64) * 100_000_000 + np.floor(p['y'] / cell).astype(np.int64)
    order = np.lexsort((-p['count'].astype(np.int64) if pick == 'heaviest' else p['z'], key))
    first = np.r_[True, key[order][1:] != key[order][:-1]]
    return p[order[first]]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--dataset', required=True)
    ap.add_argument('--run', required=True, help='the OUT folder of build_map')
    ap.add_argument('--out', required=True)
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

    err = height_error(road_surface(points, bundle, cell, path_xy))
    result = {'size_ratio_pct': stats['size_ratio_pct'], 'occupied_kept_pct': stats['occupied_kept_pct'],
              'ground_rms_m': rms(err),
              'overlay_dynamic_pct': stats['overlay']['dynamic_pct'], 'peak_rss_mb': stats['peak_rss_mb'],
              'ms_median': stats['ms_median']}
    detail = {'build_map': stats, 'ground': {
        'road_cells': int(len(err)), 'bias_m': float(np.mean(err)), 'median_abs_m': float(np.median(np.abs(err))),
        'p95_abs_m': float(np.percentile(np.abs(err), 95)), 'within_10cm_pct': float(100 * np.mean(np.abs(err) < 0.1)),
        'road_half_width_m': ROAD_HALF_WIDTH_M,
        'rms_lowest_cluster_m': rms(height_error(road_surface(points, bundle, cell, path_xy, 'lowest'))),
        'rms_whole_road_mask_m': rms(height_error(road_surface(points, bundle, cell)))}}
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump(result, f, indent=1)
    with open(os.path.join(os.path.dirname(os.path.abspath(a.out)), 'mapping_detail.json'), 'w') as f:
        json.dump(detail, f, indent=1)
    print(json.dumps(result))


if __name__ == '__main__':
    main()
