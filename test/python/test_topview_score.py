"""bench/topview_score.py: views cut from a real aerial image with known offsets and masks."""
import os
import sys

import cv2
import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, 'bench'))
import topview_score  # noqa: E402

SHARED = os.environ.get('SATLOC_SHARED_DATA', os.path.join(REPO, '..', 'shared', 'data'))
TIF = os.path.join(SHARED, 'spacenet_vegas_img0', 'RGB-PanSharpen_AOI_2_Vegas_img0.tif')
PARAMS = {'resolution': 0.25, 'behind_m': 10.0}
SHAPE = (80, 200)    # the view of config/topview_builder.yaml: 20 m x 50 m


@pytest.fixture(scope='module')
def aerial():
    if not os.path.isfile(TIF):
        pytest.skip('shared Vegas tile missing: %s' % TIF)
    from satloc.mapbundle import open_raster, raster_to_rgb
    rgb, _ = raster_to_rgb(open_raster(TIF, 'tile'), TIF, 'tile')
    return cv2.cvtColor(np.ascontiguousarray(rgb[:1150]), cv2.COLOR_RGB2GRAY)   # above the logo strip


def pose(x, y, yaw):
    T = np.eye(4)
    T[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    T[:2, 3] = x, y
    return T


def make_case(folder, grey, shift_cells, unknown_left_of_m=None):
    """A frames folder whose views are the truth seen `shift_cells` (forward, left) off the
    true pose; cells left of `unknown_left_of_m` (y above it) are unknown."""
    os.makedirs(os.path.join(folder, 'views'))
    cv2.imwrite(os.path.join(folder, 'truth.png'), grey)
    with open(os.path.join(folder, 'truth.yaml'), 'w') as f:
        f.write('origin: [0.0, 0.0]\nresolution: 0.25\n')
    truth = topview_score.load_truth(folder)
    poses = [pose(100 + 5 * k, 120 + 3 * k, 0.3 + 0.05 * k) for k in range(12)]
    with open(os.path.join(folder, 'poses.txt'), 'w') as f:
        for k, T in enumerate(poses):
            f.write('%d %s\n' % (k, ' '.join('%.9g' % v for v in T.ravel())))
    x, y = topview_score.cell_grid(PARAMS, SHAPE, 0)
    for k, T in enumerate(poses):
        view = topview_score.truth_in_view(truth, T, x + 0.25 * shift_cells[0], y + 0.25 * shift_cells[1])
        known = (x > -5) & (x < 35) & (np.abs(y) < 9)
        if unknown_left_of_m is not None:
            known &= y <= unknown_left_of_m
        for kind in ('pc', 'hg', 'vo'):
            cv2.imwrite(os.path.join(folder, 'views', '%04d_%s_grey.png' % (k, kind)),
                        np.where(known, np.nan_to_num(view), 0).astype(np.uint8))
            cv2.imwrite(os.path.join(folder, 'views', '%04d_%s_known.png' % (k, kind)), known.astype(np.uint8) * 255)
    np.savetxt(os.path.join(folder, 'views', 'times.txt'), [[k, 3.0 + k % 3, 0, 0, 0, 0] for k in range(12)])


def test_a_view_at_the_true_pose_is_aligned_and_covered(aerial, tmp_path):
    make_case(str(tmp_path / 'c'), aerial, (0.0, 0.0))
    r = topview_score.score_case(str(tmp_path / 'c'), PARAMS, warmup=3)
    assert r['frames'] == 10
    assert r['pointcloud']['align_err_px'] < 0.1
    assert r['pointcloud']['coverage_pct'] == 100.0
    assert r['pointcloud']['ms_median'] == 4.0     # the times 3, 4, 5 ms of frames 2..11 (from the K-th)


@pytest.mark.parametrize('shift', [(1.5, -2.0), (-3.0, 0.0), (0.0, 4.0)])
def test_a_shifted_view_gives_its_shift_as_the_alignment_error(aerial, tmp_path, shift):
    make_case(str(tmp_path / 'c'), aerial, shift, unknown_left_of_m=2.0)
    r = topview_score.score_case(str(tmp_path / 'c'), PARAMS, warmup=3)
    assert abs(r['homography']['align_err_px'] - np.hypot(*shift)) < 0.25
    # |y| <= 4 m, 0-20 m ahead: the rows of y from -3.875 to 1.875 of the 32 are known.
    assert r['pointcloud']['coverage_pct'] == pytest.approx(75.0)


def test_the_required_figures_are_checked_against_the_issue():
    ok = {'pointcloud': {'align_err_px': 0.4, 'coverage_pct': 95.0, 'ms_median': 6.0},
          'homography': {'align_err_px': 1.0, 'coverage_pct': 99.0}}
    slow_hills = {'pointcloud': {'align_err_px': 0.6, 'coverage_pct': 89.0, 'ms_median': 12.0},
                  'homography': {'align_err_px': 1.0, 'coverage_pct': 99.0}}
    assert all(topview_score.required({'flat': ok, 'hilly': ok}).values())
    checks = topview_score.required({'flat': ok, 'hilly': slow_hills})
    assert checks == {'flat_align_err_px_le_1': True, 'hilly_pointcloud_le_half_homography': False,
                      'coverage_pct_ge_90': False, 'ms_median_le_10': False}
