"""The evaluation on a real drive: the ground-truth poses of KITTI odometry sequence 00.

Known answers: the sequence is 3724.187 m long (the figure the KITTI literature gives), a
perfect VO has zero error, and a VO whose yaw drifts by d deg/m gives kitti_r_err close to
d on this real, non-planar 3.7 km path.
"""
import math
import os

import numpy as np
import pytest

from satloc import evaluation as ev
from satloc.tum import Trajectory, read_tum, write_tum

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.environ.get("SATLOC_SHARED_DATA", os.path.join(REPO, os.pardir, "shared", "data"))
POSES = os.path.join(DATA, "kitti00_poses", "KITTI_00_gt.txt")
TIMES = os.path.join(DATA, "kitti00_poses", "KITTI_00_gt_times.txt")

pytestmark = pytest.mark.skipif(not (os.path.exists(POSES) and os.path.exists(TIMES)),
                                reason=f"the KITTI 00 poses are not in {DATA}/kitti00_poses")

# KITTI's camera axes (x right, y down, z forward) to base_link's (x forward, y left, z up).
CAM_TO_BODY = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)


@pytest.fixture(scope="module")
def kitti00(tmp_path_factory):
    """KITTI 00 ground truth as base_link poses in a z-up frame, through a TUM file."""
    cam = np.loadtxt(POSES).reshape(-1, 3, 4)
    t = np.tile(np.eye(4), (len(cam), 1, 1))
    t[:, :3, :3] = CAM_TO_BODY @ cam[:, :, :3] @ CAM_TO_BODY.T
    t[:, :3, 3] = cam[:, :, 3] @ CAM_TO_BODY.T
    path = tmp_path_factory.mktemp("kitti00") / "ground_truth.tum"
    write_tum(path, Trajectory.from_matrices(np.loadtxt(TIMES), t))
    return read_tum(path)


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def yaw_biased_vo(gt, k):
    """Dead reckoning from the true frame-to-frame motions, each turned by k rad per metre."""
    m = gt.matrices()
    steps = np.linalg.norm(np.diff(gt.positions, axis=0), axis=1)
    out = [m[0]]
    for i, ds in enumerate(steps):
        out.append(out[-1] @ rot_z(k * ds) @ ev.invert_rigid(m[i]) @ m[i + 1])
    return Trajectory.from_matrices(gt.stamps, np.array(out))


def test_kitti00_length_and_frames(kitti00):
    assert len(kitti00) == 4541
    assert kitti00.distances()[-1] == pytest.approx(3724.187, abs=0.01)
    # The poses are 3D: the drive is not planar, so the z handling matters.
    assert np.ptp(kitti00.positions[:, 2]) > 1.0


def test_perfect_vo_on_kitti00_has_zero_error(kitti00):
    block, _, warnings = ev.vo_metrics(kitti00, kitti00)
    assert block["ate_rmse_m"] == pytest.approx(0.0, abs=1e-5)
    assert block["kitti_t_err_pct"] == pytest.approx(0.0, abs=1e-5)
    assert block["kitti_r_err_deg_per_m"] == pytest.approx(0.0, abs=1e-6)
    assert warnings == []


def test_yaw_drift_on_kitti00_gives_its_rate(kitti00):
    d = 0.005  # deg/m
    vo = yaw_biased_vo(kitti00, math.radians(d))
    block = ev.vo_metrics(kitti00, vo)[0]
    # Each sub-sequence turns by d times its true length L' (just over L), plus cross terms
    # with the real pitch and roll, which are small: within 3 %.
    assert block["kitti_r_err_deg_per_m"] == pytest.approx(d, rel=0.03)
    # Small-angle bound of the sideways miss, k L / 2 at most on average (a straight drive's).
    assert 0.0 < block["kitti_t_err_pct"] < 100 * math.radians(d) * 800 / 2
    assert block["final_error_m"] > 10.0  # 3.7 km of drift at 0.005 deg/m is not small
