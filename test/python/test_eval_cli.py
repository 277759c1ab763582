"""The evaluate command end to end on a small synthetic dataset, and its bad-input errors."""
import json
import math
import os
import subprocess

import cv2
import numpy as np
import pytest
from PIL import Image

from satloc.tum import Trajectory, write_tum, yaw_quaternions

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EVALUATE = os.path.join(REPO, "scripts", "evaluate")
MAX_PNG = 300_000

# The synthetic drive: a circle of radius 80 m about (125, 125) in a 250 m square map,
# at 10 m/s and 10 Hz, starting heading north at the circle's east point.
RADIUS, CENTRE, SPEED, RATE = 80.0, (125.0, 125.0), 10.0, 10.0
CONVERGE_AT_S = 8.0


def circle_drive(n=500, t0=200.0):
    s = np.arange(n) * SPEED / RATE
    a = s / RADIUS
    x, y = CENTRE[0] + RADIUS * np.cos(a), CENTRE[1] + RADIUS * np.sin(a)
    return Trajectory(t0 + np.arange(n) / RATE, np.column_stack([x, y, np.zeros(n)]),
                      yaw_quaternions(a + math.pi / 2))


def write_map(folder, rng, resolution=0.25, size_m=250.0):
    """A tiny map bundle: a noisy (hard to compress) satellite image with a grey ring road."""
    os.makedirs(folder)
    side = int(size_m / resolution)
    noise = rng.integers(40, 200, size=(side, side, 3), dtype=np.uint8)
    sat = cv2.GaussianBlur(noise, (3, 3), 0)
    road = np.full((side, side), 255, np.uint8)
    centre_px = (int(CENTRE[0] / resolution), int(side - CENTRE[1] / resolution))
    cv2.circle(road, centre_px, int(RADIUS / resolution), 0, int(7 / resolution))
    sat[road == 0] = (90, 90, 95)
    cv2.imwrite(os.path.join(folder, "satellite.png"), sat)
    cv2.imwrite(os.path.join(folder, "road.png"), road)
    with open(os.path.join(folder, "map.yaml"), "w") as f:
        f.write(f"satellite: satellite.png\nroad: road.png\nresolution: {resolution}\n"
                "origin: [0.0, 0.0, 0.0]\ngeo_origin: {lat: 40.52, lon: -74.46, alt: 0.0}\n")


def odom_vo(gt, scale=1.01):
    """VO in an odom frame (its own origin and heading) with a 1 % scale error."""
    p0, yaw0 = gt.positions[0], gt.yaw[0]
    c, s = math.cos(-yaw0), math.sin(-yaw0)
    d = (gt.positions - p0) * scale
    x, y = c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]
    return Trajectory(gt.stamps, np.column_stack([x, y, d[:, 2]]), yaw_quaternions(gt.yaw - yaw0))


def pf_wandering(gt):
    """20 m off until CONVERGE_AT_S, then 0.5 m off, with a little stamp jitter."""
    t = gt.stamps - gt.stamps[0]
    off = np.where(t < CONVERGE_AT_S - 1e-9, 20.0, 0.5)
    pos = gt.positions + np.column_stack([off, np.zeros(len(gt)), np.zeros(len(gt))])
    return Trajectory(gt.stamps + 0.004, pos, gt.quaternions)


@pytest.fixture
def run(tmp_path):
    rng = np.random.default_rng(3)
    dataset, out = tmp_path / "circle_drive", tmp_path / "out"
    dataset.mkdir()
    out.mkdir()
    gt = circle_drive()
    write_tum(dataset / "ground_truth.tum", gt)
    write_map(str(dataset / "map"), rng)
    write_tum(out / "trajectory_vo.tum", odom_vo(gt))
    write_tum(out / "trajectory_pf_online.tum", pf_wandering(gt))
    smoothed = Trajectory(gt.stamps, gt.positions + [0.0, 0.5, 0.0], gt.quaternions)
    write_tum(out / "trajectory_pf_smoothed.tum", smoothed)
    (out / "run.json").write_text(json.dumps({"init": "global"}))
    (out / "timing.json").write_text(json.dumps({"wall_s": 25.0, "dropped_frames": 0}))
    return dataset, out, gt


def evaluate(*args):
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, "src"), MPLBACKEND="Agg")
    return subprocess.run([EVALUATE, *map(str, args)], capture_output=True, text=True, env=env,
                          timeout=120)


def assert_small_png(path):
    assert path.exists(), path
    assert path.stat().st_size <= MAX_PNG, (path, path.stat().st_size)
    with Image.open(path) as im:
        assert im.format == "PNG"
        im.verify()
    with Image.open(path) as im:
        return im.size, len(set(im.convert("RGB").getdata()))


def test_cli_end_to_end(run):
    dataset, out, gt = run
    r = evaluate("--dataset", dataset, "--results", out)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    try:
        import satloc.mapbundle  # noqa: F401
        assert "satellite background" not in r.stderr, r.stderr
    except ImportError:
        pass
    m = json.loads((out / "metrics.json").read_text())
    assert m["dataset"] == "circle_drive" and m["frames"] == 500 and m["init"] == "global"
    assert m["distance_m"] == pytest.approx(499 * 2 * RADIUS * math.sin(SPEED / RATE / RADIUS / 2))
    assert m["pf_online"]["converged_after_s"] == pytest.approx(CONVERGE_AT_S, abs=1e-6)
    assert m["pf_online"]["ate_rmse_m"] == pytest.approx(0.5, abs=1e-5)  # counted from 8 s
    assert m["pf_smoothed"]["ate_rmse_m"] == pytest.approx(0.5, abs=1e-5)
    assert m["pf_smoothed"]["heading_max_deg"] == pytest.approx(0.0, abs=1e-5)
    # 1 % scale error on a circle: the chord of each segment is off by 1 %, less than 1 % of L.
    assert 0.5 < m["vo"]["kitti_t_err_pct"] < 1.0
    assert m["vo"]["kitti_r_err_deg_per_m"] == pytest.approx(0.0, abs=1e-6)
    assert m["vo"]["final_error_m"] == pytest.approx(0.01 * np.linalg.norm(
        gt.positions[-1] - gt.positions[0]), rel=1e-4)
    assert m["runtime"]["wall_s"] == 25.0 and m["runtime"]["dropped_frames"] == 0
    assert m["runtime"]["realtime_factor"] == pytest.approx(49.9 / 25.0)
    size, colours = assert_small_png(out / "trajectory.png")
    assert min(size) >= 300
    assert colours > 50  # the satellite background (or at least the plot) is there
    assert_small_png(out / "error.png")
    assert "pf_online" in r.stdout and "converged after 8.0 s" in r.stdout
    assert len(r.stdout.splitlines()) <= 25


def test_cli_without_a_map_warns_and_still_plots(run):
    dataset, out, _ = run
    (dataset / "map" / "map.yaml").unlink()
    r = evaluate("--dataset", dataset, "--results", out, "--init", "known")
    assert r.returncode == 0, r.stderr
    assert "map.yaml does not exist" in r.stderr
    assert_small_png(out / "trajectory.png")
    assert json.loads((out / "metrics.json").read_text())["init"] == "known"


def check_error(r, *needles):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith("evaluate: error: "), r.stderr
    for n in needles:
        assert str(n) in r.stderr, (n, r.stderr)


def test_bad_inputs(run):
    dataset, out, _ = run
    gt_path = dataset / "ground_truth.tum"
    good_gt = gt_path.read_text()
    gt_path.unlink()
    check_error(evaluate("--dataset", dataset, "--results", out), gt_path)
    gt_path.write_text(good_gt.replace("\n", " 7\n", 3))  # 9 values on lines 1-3
    check_error(evaluate("--dataset", dataset, "--results", out), f"{gt_path}:1")
    gt_path.write_text(good_gt)

    pf = out / "trajectory_pf_online.tum"
    lines = pf.read_text().splitlines(keepends=True)
    pf.write_text("".join(lines[:10] + ["nan 1 2 3 0 0 0 1\n"] + lines[10:]))
    check_error(evaluate("--dataset", dataset, "--results", out), f"{pf}:11")
    pf.write_text("".join(lines[:10] + lines[12:13] + lines[10:]))  # a stamp out of order
    check_error(evaluate("--dataset", dataset, "--results", out), f"{pf}:12", "does not increase")
    pf.write_text("".join(lines))

    (out / "run.json").write_text('{"init": "sideways"}')
    check_error(evaluate("--dataset", dataset, "--results", out), out / "run.json", "init")
    (out / "run.json").write_text('{"init": ')
    check_error(evaluate("--dataset", dataset, "--results", out), out / "run.json", "JSON")
    (out / "run.json").unlink()
    (out / "timing.json").write_text('{"wall_s": "long"}')
    check_error(evaluate("--dataset", dataset, "--results", out), out / "timing.json", "wall_s")
    (out / "timing.json").unlink()

    (out / "metrics.json").mkdir()  # cannot be replaced by a file
    check_error(evaluate("--dataset", dataset, "--results", out), f"cannot write {out / 'metrics.json'}")
    (out / "metrics.json").rmdir()

    for name in ("vo", "pf_online", "pf_smoothed"):
        (out / f"trajectory_{name}.tum").unlink()
    check_error(evaluate("--dataset", dataset, "--results", out), out, "no trajectory")
    check_error(evaluate("--dataset", dataset / "nope", "--results", out), dataset / "nope")
    r = evaluate("--results", out)
    assert r.returncode == 2 and "--dataset" in r.stderr and "Traceback" not in r.stderr


def test_large_figures_are_reencoded_below_the_limit():
    import io

    import matplotlib.pyplot as plt

    from satloc import plots

    rng = np.random.default_rng(5)
    fig, ax = plt.subplots(figsize=(8, 8))
    ax.imshow(rng.integers(0, 255, size=(800, 800, 3), dtype=np.uint8))
    data = plots._figure_png(fig, max_bytes=150_000)  # raw, this figure is ~1.5 MB
    assert len(data) <= 150_000
    with Image.open(io.BytesIO(data)) as im:
        assert im.format == "PNG" and min(im.size) >= 200


def test_scale_bar_lengths():
    from satloc import plots

    assert plots.nice_length(250.0) == 50.0
    assert plots.nice_length(1000.0) == 200.0
    assert plots.nice_length(30.0) == 5.0


def test_cli_paths_outside_the_map_warn(run):
    pytest.importorskip("satloc.mapbundle")
    dataset, out, _ = run
    yaml_path = dataset / "map" / "map.yaml"
    text = yaml_path.read_text().replace("origin: [0.0, 0.0, 0.0]", "origin: [5000.0, 0.0, 0.0]")
    yaml_path.write_text(text)
    r = evaluate("--dataset", dataset, "--results", out)
    assert r.returncode == 0, r.stderr
    assert "outside the satellite image" in r.stderr
    assert_small_png(out / "trajectory.png")
