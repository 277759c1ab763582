"""build_map (DESIGN §5) on the ci_small fixture with its ground-truth poses: the merged
cloud's road surface lies at the true ground under the vehicle, every valid point is
accounted for, the overlay's georeference is consistent; bad inputs get clear messages."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
sys.path.insert(0, os.path.join(REPO, 'src'))

from satloc.tum import read_tum  # noqa: E402

FIXTURES = os.environ.get('SATLOC_FIXTURES', os.path.join(REPO, 'build', 'ws', 'build', 'satloc_fixtures'))
CI_SMALL = os.path.join(FIXTURES, 'ci_small')
PLY_DTYPE = np.dtype([('x', '<f4'), ('y', '<f4'), ('z', '<f4'), ('red', 'u1'), ('green', 'u1'), ('blue', 'u1'),
                      ('count', '<u4')])


def _why_not():
    if subprocess.run(['rospack', 'find', 'satloc'], capture_output=True).returncode != 0:
        return 'rospack cannot find satloc: source build/env.sh'
    if not os.path.isfile(os.path.join(CI_SMALL, 'drive.bag')):
        return 'no ci_small fixture in %s: build the tests (catkin_make tests)' % FIXTURES
    return None


needs_build = pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'),
                                 reason=str(_why_not()))


def build_map(*args):
    return subprocess.run(['rosrun', 'satloc', 'build_map'] + list(args), capture_output=True, text=True,
                          timeout=600)


def read_ply(path):
    with open(path, 'rb') as f:
        header = []
        while not header or header[-1] != 'end_header':
            header.append(f.readline().decode().strip())
        points = np.fromfile(f, dtype=PLY_DTYPE)
    n = int([h for h in header if h.startswith('element vertex')][0].split()[-1])
    return header, n, points


@pytest.fixture(scope='module')
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp('build_map')
    r = build_map('--dataset', CI_SMALL, '--trajectory', os.path.join(CI_SMALL, 'ground_truth.tum'),
                  '--out', str(out), '--every', '2', '--labels', '--pcd', '--quiet')
    assert r.returncode == 0, r.stdout + r.stderr
    return out, json.loads((out / 'build_map.json').read_text())


@needs_build
def test_cloud_file_and_counts(built):
    out, stats = built
    header, n, points = read_ply(str(out / 'cloud.ply'))
    assert 'format binary_little_endian 1.0' in header and 'property uint count' in header
    assert n == len(points) == stats['cloud_points'] > 0
    pairs = len(read_tum(os.path.join(CI_SMALL, 'ground_truth.tum')).stamps)
    assert stats['pairs_used'] == (pairs + 1) // 2 and stats['pairs_without_pose'] == 0  # every 2nd pair
    # Every valid point merged into exactly one cluster: the counts add up to the points offered,
    # less those each filter reports.
    f = stats['filters']
    assert int(points['count'].sum()) == (stats['raw_points'] - f['invalid_points'] - f['out_of_range_points'] -
                                          f['dropped_points'] - f['far_dropped_points'] - f['outlier_points'])
    assert f['outlier_clusters'] == (f['far_clusters'] + f['passed_clusters'] + f['few_frames_clusters'] +
                                     f['few_points_clusters'] + f['transient_clusters'])
    assert f['drop_floating_transients'] and 0 <= f['transient_cells'] <= f['transient_clusters']
    assert f['merged_clusters'] == stats['cloud_points'] + f['outlier_clusters']
    assert np.isfinite(points['x']).all() and (points['count'] >= 1).all()
    # The thinning puts each run of neighbours in the cell of its mean, at most point_spacing_m
    # from each of its points: a few raw cells on cell borders are left to their neighbour.
    assert 0 < f['thinned_points'] < stats['raw_points'] and f['point_spacing_m'] == 0.025
    assert 95.0 <= stats['occupied_kept_pct'] <= 100.0  # issue 9's bound; 98.7 % here, 99.4 % on paper_2km
    assert stats['occupied_kept_pct'] == pytest.approx(100.0 * stats['kept_cells'] / stats['raw_cells'])
    assert (out / 'cloud.pcd').stat().st_size > 0
    # The compact grid file: 6 bytes a cluster (the same clusters) and 144 a tile, plus its header.
    assert stats['grid_bytes'] == (out / 'cloud_grid.ply').stat().st_size
    header = (out / 'cloud_grid.ply').read_bytes().split(b'end_header\n')[0]
    assert b'element cluster %d' % stats['cloud_points'] in header
    assert stats['grid_bytes'] == len(header) + 11 + 144 * stats['grid_tiles'] + 6 * stats['cloud_points']
    assert stats['size_ratio_pct'] == pytest.approx(100.0 * stats['grid_bytes'] / (16 * stats['raw_points']), rel=1e-3)


@needs_build
def test_without_thinning_every_raw_cell_is_kept(tmp_path):
    config = tmp_path / 'no_thinning.yaml'
    # (The floating transients are the one filter that may leave out a whole cell.)
    config.write_text('point_spacing_m: 0.0\ndrop_floating_transients: false\n')
    r = build_map('--dataset', CI_SMALL, '--trajectory', os.path.join(CI_SMALL, 'ground_truth.tum'),
                  '--out', str(tmp_path), '--every', '10', '--config', str(config), '--quiet')
    assert r.returncode == 0, r.stdout + r.stderr
    stats = json.loads((tmp_path / 'build_map.json').read_text())
    f = stats['filters']
    assert f['thinned_points'] == stats['raw_points'] and f['max_range_m'] == 0 and f['dropped_points'] == 0
    assert stats['kept_cells'] == stats['raw_cells'] > 0  # no range limit, memory bound not reached


@needs_build
def test_road_surface_lies_on_the_true_ground(built):
    """base_link is on the ground under the camera (DESIGN §2): near each ground-truth pose
    (seen from the frames before it), the lowest merged cluster is the road at the pose's z."""
    out, _ = built
    _, _, points = read_ply(str(out / 'cloud.ply'))
    gt = read_tum(os.path.join(CI_SMALL, 'ground_truth.tum'))
    xyz = np.c_[points['x'], points['y'], points['z']]
    errors = []
    for k in range(40, len(gt.stamps), 10):  # from 4 s on, the road under the car was seen ahead
        p = gt.positions[k]
        near = xyz[np.hypot(xyz[:, 0] - p[0], xyz[:, 1] - p[1]) < 0.5]
        assert len(near) > 20, 'no merged road points within 0.5 m of pose %d' % k
        errors.append(np.median(near[:, 2]) - p[2])
    errors = np.abs(errors)
    assert np.median(errors) < 0.05 and errors.max() < 0.15, errors


@needs_build
def test_overlay_is_georeferenced(built):
    out, stats = built
    import cv2
    img = cv2.imread(str(out / 'overlay.png'))
    ov = stats['overlay']
    assert img.shape[1] == ov['width'] and img.shape[0] == ov['height']
    meta = yaml.safe_load((out / 'overlay.yaml').read_text())
    assert meta['satellite'] == 'overlay.png' and meta['resolution'] == pytest.approx(0.05)
    world = [float(v) for v in (out / 'overlay.pgw').read_text().split()]
    x0, y0 = meta['origin'][:2]
    assert world == pytest.approx([0.05, 0, 0, -0.05, x0 + 0.025, y0 + (img.shape[0] - 0.5) * 0.05])
    # The corridor covers the drive: every ground-truth position lies inside the image.
    gt = read_tum(os.path.join(CI_SMALL, 'ground_truth.tum'))
    u = (gt.positions[:, 0] - x0) / 0.05
    v = img.shape[0] - (gt.positions[:, 1] - y0) / 0.05
    assert (u >= 0).all() and (u < img.shape[1]).all() and (v >= 0).all() and (v < img.shape[0]).all()
    assert ov['road_px'] > 0.3 * ov['known_px'] and ov['labelled_pairs'] == 21  # labels on every 10th pair, all even
    assert ov['road_labelled_px'] > 0 and ov['dynamic_pct'] < 5.0


@needs_build
def test_bad_inputs_are_named(tmp_path):
    r = build_map('--dataset', CI_SMALL, '--trajectory', str(tmp_path / 'missing.tum'), '--out', str(tmp_path))
    assert r.returncode == 1 and 'missing.tum' in r.stderr and 'Traceback' not in r.stderr
    far = tmp_path / 'elsewhen.tum'
    far.write_text('5.0 0 0 0 0 0 0 1\n6.0 1 0 0 0 0 0 1\n')
    r = build_map('--dataset', CI_SMALL, '--trajectory', str(far), '--out', str(tmp_path / 'o'))
    assert r.returncode == 1 and 'no stereo pair of the bag has a pose' in r.stderr
    r = build_map('--dataset', CI_SMALL, '--every', 'two')
    assert r.returncode == 2 and "--every needs an integer, not 'two'" in r.stderr
    r = build_map('--dataset', str(tmp_path), '--trajectory', str(far), '--out', str(tmp_path / 'o'))
    assert r.returncode == 1 and str(tmp_path) in r.stderr
