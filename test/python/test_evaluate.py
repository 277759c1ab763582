"""Known-answer tests of satloc.evaluation and satloc.tum (the evaluate tool's core)."""
import json
import math
import os

import numpy as np
import pytest

from satloc import evaluation as ev
from satloc.tum import Trajectory, TumError, read_tum, write_tum, yaw_quaternions

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DESIGN = os.path.join(REPO, os.pardir, "shared", "DESIGN.md")


def planar(stamps, x, y, yaw, z=None):
    """A trajectory in the plane from per-frame x, y (m) and yaw (rad)."""
    z = np.zeros(len(stamps)) if z is None else z
    return Trajectory(stamps, np.column_stack([x, y, z]), yaw_quaternions(yaw))


def straight(n=1001, ds=1.0, rate=10.0, t0=1000.0):
    """n frames along +x, ds metres apart, at rate Hz."""
    s = np.arange(n) * ds
    return planar(t0 + np.arange(n) / rate, s, np.zeros(n), np.zeros(n))


def arc(n, ds, curvature, rate=10.0, t0=1000.0):
    """n frames on a circle of the given curvature (1/m) starting at the origin heading +x,
    ds metres of arc apart: the path of a vehicle whose yaw drifts by curvature rad/m."""
    s = np.arange(n) * ds
    k = curvature
    return planar(t0 + np.arange(n) / rate, np.sin(k * s) / k, (1 - np.cos(k * s)) / k, k * s)


def wavy(n=600, rate=10.0, t0=50.0):
    """A curvy planar drive: x forward 1 m per frame, y a sine, yaw along the path."""
    x = np.arange(n, dtype=float)
    y = 20 * np.sin(x / 60)
    yaw = np.arctan2(np.gradient(y), np.gradient(x))
    return planar(t0 + np.arange(n) / rate, x, y, yaw)


def shifted(traj, dx, dy):
    return planar(traj.stamps, traj.positions[:, 0] + dx, traj.positions[:, 1] + dy, traj.yaw)


# ------------------------------------------------------------------ PF figures
def test_constant_2m_offset_gives_exactly_2m():
    gt = wavy()
    est = shifted(gt, 1.2, -1.6)  # |(1.2, -1.6)| = 2
    block, series, warnings = ev.pf_metrics(gt, est, "known")
    for key in ("ate_rmse_m", "max_error_m", "p95_error_m", "final_error_m"):
        assert block[key] == pytest.approx(2.0, abs=1e-9), key
    assert block["heading_rmse_deg"] == pytest.approx(0.0, abs=1e-9)
    assert block["converged_after_s"] == 0.0
    assert np.allclose(series.errors_m, 2.0, atol=1e-9)
    assert warnings == []


def test_pf_errors_ignore_z_and_are_not_aligned():
    gt = wavy()
    # A 3 m offset in z only is no horizontal error; a rotation about the start is not undone.
    up = planar(gt.stamps, gt.positions[:, 0], gt.positions[:, 1], gt.yaw, z=np.full(len(gt), 3.0))
    assert ev.pf_metrics(gt, up, "known")[0]["ate_rmse_m"] == pytest.approx(0.0, abs=1e-12)
    c, s = math.cos(0.01), math.sin(0.01)
    x, y = gt.positions[:, 0], gt.positions[:, 1]
    rotated = planar(gt.stamps, c * x - s * y, s * x + c * y, gt.yaw + 0.01)
    block = ev.pf_metrics(gt, rotated, "known")[0]
    final_radius = math.hypot(x[-1], y[-1])
    assert block["final_error_m"] == pytest.approx(2 * final_radius * math.sin(0.005), rel=1e-9)
    assert block["heading_max_deg"] == pytest.approx(math.degrees(0.01), rel=1e-9)


def wander_then_converge(gt, bad_until_s=30.0, t_blip=12.0):
    """The estimate is 20 m off, except a 2 m blip at t_blip, until bad_until_s; then 1 m off."""
    t = gt.stamps - gt.stamps[0]
    off = np.where(t < bad_until_s, 20.0, 1.0)
    off[np.argmin(np.abs(t - t_blip))] = 2.0
    return planar(gt.stamps, gt.positions[:, 0], gt.positions[:, 1] + off, gt.yaw)


def test_wander_off_and_back_gives_converged_after_s():
    gt = straight(n=1000)  # 100 s at 10 Hz
    est = wander_then_converge(gt)
    block, _, warnings = ev.pf_metrics(gt, est, "global")
    assert block["converged_after_s"] == pytest.approx(30.0, abs=1e-9)
    # Counted from frame 300 on, where the error is 1 m everywhere.
    assert block["ate_rmse_m"] == pytest.approx(1.0, abs=1e-12)
    assert block["max_error_m"] == pytest.approx(1.0, abs=1e-12)
    assert warnings == []
    # With a known start the count begins at frame 0 (converged_after_s is still reported).
    known = ev.pf_metrics(gt, est, "known")[0]
    assert known["converged_after_s"] == pytest.approx(30.0, abs=1e-9)
    expected = math.sqrt((299 * 20.0 ** 2 + 2.0 ** 2 + 700 * 1.0 ** 2) / 1000)
    assert known["ate_rmse_m"] == pytest.approx(expected, rel=1e-12)
    assert known["max_error_m"] == pytest.approx(20.0)


def test_smoothed_counts_from_the_online_convergence_time():
    gt = straight(n=1000)
    smoothed = wander_then_converge(gt, bad_until_s=10.0)
    block = ev.pf_metrics(gt, smoothed, "global", "pf_smoothed", start_after_s=30.0)[0]
    assert "converged_after_s" not in block
    assert block["ate_rmse_m"] == pytest.approx(1.0, abs=1e-12)
    # On its own it would count from 10 s, including the 2 m blip at 12 s (frames 100-999).
    own = ev.pf_metrics(gt, smoothed, "global", "pf_smoothed")[0]
    assert own["ate_rmse_m"] == pytest.approx(math.sqrt((899 + 4) / 900), rel=1e-12)


def test_never_converged_gives_null_and_all_frames():
    gt = straight(n=200)
    est = shifted(gt, 0.0, 8.0)
    block, _, warnings = ev.pf_metrics(gt, est, "global")
    assert block["converged_after_s"] is None
    assert block["ate_rmse_m"] == pytest.approx(8.0)
    assert any("never converged" in w for w in warnings)


def test_convergence_index_cases():
    assert ev.convergence_index([1, 2, 3]) == 0
    assert ev.convergence_index([9, 1, 9, 1, 1]) == 3
    assert ev.convergence_index([1, 1, 6]) is None
    assert ev.convergence_index([5.0, 4.999]) == 1  # "below 5 m" is strict


def test_heading_wraps_around():
    stamps = np.arange(10) * 0.1
    zero = np.zeros(10)
    gt = planar(stamps, zero, zero, np.full(10, math.radians(179.0)))
    est = planar(stamps, zero, zero, np.full(10, math.radians(-179.0)))
    block = ev.pf_metrics(gt, est, "known")[0]
    assert block["heading_rmse_deg"] == pytest.approx(2.0, abs=1e-9)
    assert block["heading_max_deg"] == pytest.approx(2.0, abs=1e-9)
    assert ev.wrap_deg([180.0, -180.0, 181.0, -181.0, 359.0]) == pytest.approx([-180, -180, -179, 179, -1])


# ------------------------------------------------------------------ association
def test_association_with_jitter_and_a_missing_frame():
    rng = np.random.default_rng(7)
    gt = np.arange(50) * 0.1 + 100.0
    est = gt + rng.uniform(-0.008, 0.008, size=50)
    keep = np.ones(50, bool)
    keep[[5, 17]] = False
    est = est[keep]
    est = np.sort(np.append(est, 100.0 + 3.05))  # a stray stamp 0.05 s from any frame
    i_gt, i_est = ev.associate(gt, est)
    assert list(i_gt) == [i for i in range(50) if i not in (5, 17)]
    assert np.all(np.abs(est[i_est] - gt[i_gt]) <= 0.008)
    assert 100.0 + 3.05 not in est[i_est]
    # Beyond the tolerance nothing matches; no interpolation.
    i_gt, _ = ev.associate(gt, gt + 0.03)
    assert len(i_gt) == 0


def test_association_is_one_to_one_keeping_the_closer():
    i_ref, i_est = ev.associate([0.0, 0.015], [0.01], max_diff=0.02)
    assert list(i_ref) == [1] and list(i_est) == [0]


def test_no_overlap_in_time_is_an_error_naming_the_file():
    gt = straight(n=50)
    est = planar(gt.stamps + 500.0, gt.positions[:, 0], gt.positions[:, 1], gt.yaw)
    est.source = "OUT/trajectory_pf_online.tum"
    with pytest.raises(ev.EvaluationError, match="trajectory_pf_online.tum"):
        ev.pf_metrics(gt, est, "known")


# ------------------------------------------------------------------ VO figures
def kitti_yaw_drift_expected(n, ds, k):
    """The KITTI devkit's figures for a straight ground truth and an arc of curvature k,
    derived by hand: a segment from `first` ends at the first frame beyond L metres, i.e.
    L' = (floor(L/ds) + 1) ds of arc; its relative rotation error is k L', and its
    translation error the distance between the straight L' and the arc's chord."""
    t_errs, r_errs = [], []
    for first in range(0, n, 10):
        for length in ev.KITTI_LENGTHS_M:
            steps = int(math.floor(length / ds + 1e-9)) + 1
            if first + steps >= n:
                continue
            arc_len = steps * ds
            chord = np.array([math.sin(k * arc_len) / k, (1 - math.cos(k * arc_len)) / k])
            t_errs.append(np.linalg.norm(np.array([arc_len, 0.0]) - chord) / length)
            r_errs.append(k * arc_len / length)
    return 100 * np.mean(t_errs), math.degrees(np.mean(r_errs))


@pytest.mark.parametrize("d_deg_per_m", [0.002, 0.01])
def test_pure_yaw_drift_gives_kitti_r_err(d_deg_per_m):
    gt = straight(n=1001, ds=1.0)  # 1 km
    k = math.radians(d_deg_per_m)
    vo = arc(1001, 1.0, k)
    block, _, warnings = ev.vo_metrics(gt, vo)
    t_exp, r_exp = kitti_yaw_drift_expected(1001, 1.0, k)
    assert block["kitti_r_err_deg_per_m"] == pytest.approx(r_exp, rel=1e-9)
    # The devkit's segments overshoot L by one frame (1 m): r_err = d (L+1)/L on average.
    assert block["kitti_r_err_deg_per_m"] == pytest.approx(d_deg_per_m, rel=0.01)
    assert block["kitti_t_err_pct"] == pytest.approx(t_exp, rel=1e-9)
    # Small-angle bound: the chord's sideways miss is about k L^2 / 2, so t_err ~ k L / 2.
    mean_len = np.mean(ev.KITTI_LENGTHS_M)
    assert block["kitti_t_err_pct"] < 100 * k * 801 / 2
    assert block["kitti_t_err_pct"] > 100 * k * 100 / 2
    assert block["kitti_t_err_pct"] == pytest.approx(100 * k * mean_len / 2, rel=0.4)
    # Horizontal errors: the end of a 1 km arc is off by the chord miss.
    end = np.array([math.sin(k * 1000) / k, (1 - math.cos(k * 1000)) / k])
    assert block["final_error_m"] == pytest.approx(np.linalg.norm(end - [1000.0, 0.0]), rel=1e-9)
    assert block["lost_frames"] == 0 and warnings == []


def test_vo_is_anchored_at_the_true_start_pose():
    gt = wavy()
    # The same motion expressed in an odom frame rotated by 40 deg and shifted: anchoring
    # must undo it exactly (T_gt(0) T_vo(0)^-1 T_vo(t)).
    a = math.radians(40.0)
    x, y = gt.positions[:, 0], gt.positions[:, 1]
    odom = planar(gt.stamps, math.cos(a) * x - math.sin(a) * y + 30,
                  math.sin(a) * x + math.cos(a) * y - 12, gt.yaw + a, z=np.full(len(gt), 2.0))
    block, series, _ = ev.vo_metrics(gt, odom, lost_frames=3)
    assert block["ate_rmse_m"] == pytest.approx(0.0, abs=1e-6)
    assert block["kitti_t_err_pct"] == pytest.approx(0.0, abs=1e-6)
    assert block["kitti_r_err_deg_per_m"] == pytest.approx(0.0, abs=1e-6)
    assert block["lost_frames"] == 3
    assert np.allclose(series.trajectory.positions, gt.positions, atol=1e-6)


def test_vo_shorter_than_100m_has_null_kitti():
    gt = straight(n=90, ds=1.0)
    block, _, warnings = ev.vo_metrics(gt, gt)
    assert block["kitti_t_err_pct"] is None and block["kitti_r_err_deg_per_m"] is None
    assert block["ate_rmse_m"] == pytest.approx(0.0)
    assert any("shorter than 100 m" in w for w in warnings)


# ------------------------------------------------------------------ TUM files
def test_tum_round_trip_and_comments(tmp_path):
    gt = wavy(n=20)
    path = tmp_path / "t.tum"
    write_tum(path, gt, header="made by a test")
    text = path.read_text()
    assert text.startswith("# made by a test\n")
    path.write_text(text.replace("\n", "\n\n", 3) + "# trailing comment\n")
    back = read_tum(path)
    assert len(back) == 20
    assert np.allclose(back.stamps, gt.stamps, atol=1e-9)
    assert np.allclose(back.positions, gt.positions, atol=1e-6)
    assert np.allclose(back.yaw, gt.yaw, atol=1e-8)
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".tmp_")]


def test_yaw_is_from_east_counter_clockwise(tmp_path):
    path = tmp_path / "north.tum"
    s = math.sqrt(0.5)
    path.write_text(f"1.0 0 0 0 0 0 {s} {s}\n2.0 0 0 0 0 0 1 0\n")  # +90 deg about z, then 180
    t = read_tum(path)
    assert t.yaw[0] == pytest.approx(math.pi / 2)
    assert abs(t.yaw[1]) == pytest.approx(math.pi)


@pytest.mark.parametrize("content, message", [
    ("1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n", ":2: expected 8 values"),
    ("1 0 0 0 0 0 0 1\n2 0 nan 0 0 0 0 1\n", ":2: NaN"),
    ("1 0 0 0 0 0 0 1\n# c\n0.5 0 0 0 0 0 0 1\n", ":3: stamp 0.500000000 does not increase"),
    ("1 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n", ":2: stamp"),
    ("1 0 0 0 0 0 0 x\n", ":1: not a number"),
    ("1 0 0 0 0 0 0 0\n", ":1: the quaternion"),
    ("# only a comment\n\n", "no poses"),
])
def test_malformed_tum_names_file_and_line(tmp_path, content, message):
    path = tmp_path / "bad.tum"
    path.write_text(content)
    with pytest.raises(TumError) as info:
        read_tum(path)
    assert str(path) in str(info.value) and message in str(info.value)


# ------------------------------------------------------------------ metrics.json
EXPECTED_KEYS = {
    "dataset": None, "frames": None, "distance_m": None, "init": None,
    "vo": {"ate_rmse_m", "max_error_m", "final_error_m", "kitti_t_err_pct",
           "kitti_r_err_deg_per_m", "lost_frames"},
    "pf_online": {"ate_rmse_m", "max_error_m", "p95_error_m", "final_error_m",
                  "heading_rmse_deg", "heading_max_deg", "converged_after_s",
                  # issue 13's integrity figures (null without OUT/integrity.csv)
                  "radius95_exceed_pct", "radius99_exceed_pct", "lost_pct", "silent_wrong_s", "radius95_median_m"},
    "pf_smoothed": {"ate_rmse_m", "max_error_m", "p95_error_m", "final_error_m",
                    "heading_rmse_deg", "heading_max_deg"},
    "runtime": {"wall_s", "realtime_factor", "dropped_frames"},
}


def key_tree(d):
    return {k: (set(v) if isinstance(v, dict) else None) for k, v in d.items()}


def design_metrics_example():
    """The metrics.json example of DESIGN §4, parsed, or None if DESIGN.md is not there."""
    if not os.path.exists(DESIGN):
        return None
    text = open(DESIGN, encoding="utf-8").read()
    start = text.index("```json", text.index("metrics.json")) + len("```json")
    return json.loads(text[start:text.index("```", start)])


def write_run(dataset, results, names=("vo", "pf_online", "pf_smoothed")):
    gt = wavy()
    os.makedirs(dataset, exist_ok=True)
    os.makedirs(results, exist_ok=True)
    write_tum(os.path.join(dataset, "ground_truth.tum"), gt)
    for name in names:
        write_tum(os.path.join(results, f"trajectory_{name}.tum"), shifted(gt, 0.0, 1.0))
    return gt


def test_metrics_keys_equal_design(tmp_path):
    write_run(tmp_path / "drive_a", tmp_path / "out")
    result = ev.evaluate_run(str(tmp_path / "drive_a"), str(tmp_path / "out"))
    assert key_tree(result.metrics) == EXPECTED_KEYS
    example = design_metrics_example()
    if example is not None:  # DESIGN §4's keys, plus issue 13's integrity keys under pf_online
        design = key_tree(example)
        design["pf_online"] |= set(ev.INTEGRITY_KEYS)
        assert key_tree(result.metrics) == design
    assert list(result.metrics) == list(EXPECTED_KEYS)  # the DESIGN's order too
    ev.write_metrics(tmp_path / "out" / "metrics.json", result.metrics)
    back = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert back["dataset"] == "drive_a" and back["frames"] == 600 and back["init"] == "known"
    assert back["pf_online"]["ate_rmse_m"] == pytest.approx(1.0)
    assert back["runtime"] == {"wall_s": None, "realtime_factor": None, "dropped_frames": None}


def _write_integrity(path, stamps, lost, r95, r99):
    path.write_text("stamp,lost,radius95_m,radius99_m\n" + "".join(
        "%.6f,%d,%.3f,%.3f\n" % row for row in zip(stamps, lost, r95, r99)))


def test_integrity_figures_against_a_known_error(tmp_path):
    """pf_online is 1 m off everywhere; 10 % of the frames have radius95 0.5 m (exceeded) and
    2 % radius99 0.8 m; 30 frames (3 s at 10 Hz) are flagged lost."""
    gt = write_run(tmp_path / "d", tmp_path / "o")
    n = len(gt)
    r95 = np.where(np.arange(n) % 10 == 0, 0.5, 2.0)
    r99 = np.where(np.arange(n) % 50 == 0, 0.8, 3.0)
    lost = (np.arange(n) >= 100) & (np.arange(n) < 130)
    _write_integrity(tmp_path / "o" / "integrity.csv", gt.stamps, lost, r95, r99)
    pf = ev.evaluate_run(str(tmp_path / "d"), str(tmp_path / "o")).metrics["pf_online"]
    assert pf["radius95_exceed_pct"] == pytest.approx(10.0)
    assert pf["radius99_exceed_pct"] == pytest.approx(2.0)
    assert pf["lost_pct"] == pytest.approx(100.0 * 30 / n)
    assert pf["radius95_median_m"] == pytest.approx(2.0)
    assert pf["silent_wrong_s"] == 0.0  # 1 m is never over 10 m


def test_integrity_of_another_run_is_refused_naming_the_file(tmp_path):
    gt = write_run(tmp_path / "d", tmp_path / "o")
    n = len(gt)
    _write_integrity(tmp_path / "o" / "integrity.csv", gt.stamps + 1000.0, np.zeros(n), np.ones(n), np.ones(n))
    with pytest.raises(ev.EvaluationError) as info:
        ev.evaluate_run(str(tmp_path / "d"), str(tmp_path / "o"))
    assert str(tmp_path / "o" / "integrity.csv") in str(info.value) and "no row within" in str(info.value)


def test_silent_wrong_is_the_longest_stretch_over_10_m_not_flagged_lost():
    t = np.arange(0.0, 10.0, 0.1)
    e = np.zeros_like(t)
    e[10:30] = 12.0   # 2.0 s wrong, not flagged
    e[50:90] = 20.0   # 4.0 s wrong, but flagged lost from 5.5 s: 0.5 s silent
    lost = np.zeros(len(t), dtype=bool)
    lost[55:90] = True
    e[95:] = 11.0     # wrong to the end: 9.9 - 9.5 = 0.4 s
    assert ev.longest_silent_wrong_s(t, e, lost) == pytest.approx(2.0)
    lost[:] = True
    assert ev.longest_silent_wrong_s(t, e, lost) == 0.0


@pytest.mark.parametrize("content, message", [
    ("stamp,x\n1,0,1,1\n", "the header is"),
    ("stamp,lost,radius95_m,radius99_m\n1,0,1\n", ":2: not four numbers"),
    ("stamp,lost,radius95_m,radius99_m\n1,2,1,1\n", ":2: lost must be 0 or 1"),
    ("stamp,lost,radius95_m,radius99_m\n1,0,nan,1\n", ":2: lost must be 0 or 1 and the radii finite"),
    ("stamp,lost,radius95_m,radius99_m\n", "no row after the header"),
])
def test_bad_integrity_csv_names_the_file_and_line(tmp_path, content, message):
    path = tmp_path / "integrity.csv"
    path.write_text(content)
    with pytest.raises(ev.EvaluationError) as info:
        ev.read_integrity(str(path))
    assert str(path) in str(info.value) and message in str(info.value)
    assert ev.read_integrity(str(tmp_path / "none.csv")) is None


def test_missing_trajectory_gives_null_block_and_warning(tmp_path):
    gt = write_run(tmp_path / "d", tmp_path / "o", names=("pf_online",))
    (tmp_path / "o" / "run.json").write_text('{"init": "global"}')
    (tmp_path / "o" / "timing.json").write_text('{"wall_s": 30.0, "dropped_frames": 4, "stereo_ms": 80}')
    result = ev.evaluate_run(str(tmp_path / "d"), str(tmp_path / "o"))
    m = result.metrics
    assert m["vo"] == {k: None for k in EXPECTED_KEYS["vo"]}
    assert m["pf_smoothed"] == {k: None for k in EXPECTED_KEYS["pf_smoothed"]}
    assert any("trajectory_vo.tum does not exist" in w for w in result.warnings)
    assert m["init"] == "global"
    duration = gt.stamps[-1] - gt.stamps[0]
    assert m["runtime"] == {"wall_s": 30.0, "realtime_factor": pytest.approx(duration / 30.0),
                            "dropped_frames": 4}
    assert m["distance_m"] == pytest.approx(gt.distances()[-1])
    # --init overrides run.json.
    assert ev.evaluate_run(str(tmp_path / "d"), str(tmp_path / "o"), "known").metrics["init"] == "known"


def test_lost_frames_file(tmp_path):
    path = tmp_path / "vo_lost.txt"
    assert ev.read_lost_frames(str(path)) == 0
    path.write_text("# stamps of lost frames\n12.5\n13.0  # two\n\n12.5\n")
    assert ev.read_lost_frames(str(path)) == 2
    path.write_text("12.5\nabc\n")
    with pytest.raises(ev.EvaluationError, match="vo_lost.txt:2"):
        ev.read_lost_frames(str(path))
