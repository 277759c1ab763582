"""Trajectory metrics of a localization run against ground truth (DESIGN §4).

- Association: each ground-truth stamp takes the nearest estimate stamp within a
  tolerance (0.02 s by default, like evo's `associate`), one to one; poses are never
  interpolated.
- PF (`pf_online`, `pf_smoothed`): horizontal (x-y) error in `map` per associated frame,
  with no alignment. `converged_after_s` is the time (from the first ground-truth stamp) of
  the first frame after which the error stays below CONVERGENCE_RADIUS_M. With init
  "global" the figures are counted from that frame (the smoothed trajectory uses the
  online filter's convergence time, or its own when there is no online trajectory); with
  init "known" from frame 0. If the filter never converges, converged_after_s is None and
  the figures cover all frames. p95_error_m is numpy's linearly interpolated 95th
  percentile; heading errors are yaw differences wrapped to [-180, 180) degrees.
- VO: anchored at the true start pose, T_gt(0) T_vo(0)^-1 T_vo(t), then horizontal errors
  like the PF, and the KITTI odometry metric (devkit definition: sub-sequences of 100 to
  800 m by distance along the ground truth, a first frame every 10 frames).
  `lost_frames` counts the stamps listed in OUT/vo_lost.txt (one stamp in seconds per line,
  '#' comments allowed), 0 when the file does not exist.
- Integrity (pf_online, from OUT/integrity.csv, issue 13): at each frame of the online
  estimate with an integrity row (the same stamps), whether its error exceeds radius95_m and
  radius99_m (`radius95_exceed_pct`, `radius99_exceed_pct`, over every such frame, the global
  phase included), the share of frames flagged lost (`lost_pct`), `silent_wrong_s`, the
  longest stretch of time with the error over SILENT_WRONG_M while lost was false (from its
  first frame to the frame after its last), and `radius95_median_m`. Null without the file.
"""
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from satloc.tum import TumError, Trajectory, atomic_write_text, read_tum

DEFAULT_MAX_DIFF_S = 0.02
CONVERGENCE_RADIUS_M = 5.0
KITTI_LENGTHS_M = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
KITTI_STEP_FRAMES = 10
INIT_MODES = ("known", "global")
TRAJECTORY_NAMES = ("vo", "pf_online", "pf_smoothed")

VO_KEYS = ("ate_rmse_m", "max_error_m", "final_error_m", "kitti_t_err_pct",
           "kitti_r_err_deg_per_m", "lost_frames")
PF_SMOOTHED_KEYS = ("ate_rmse_m", "max_error_m", "p95_error_m", "final_error_m",
                    "heading_rmse_deg", "heading_max_deg")
INTEGRITY_KEYS = ("radius95_exceed_pct", "radius99_exceed_pct", "lost_pct", "silent_wrong_s", "radius95_median_m")
PF_ONLINE_KEYS = PF_SMOOTHED_KEYS + ("converged_after_s",) + INTEGRITY_KEYS
SILENT_WRONG_M = 10.0
RUNTIME_KEYS = ("wall_s", "realtime_factor", "dropped_frames")
BLOCK_KEYS = {"vo": VO_KEYS, "pf_online": PF_ONLINE_KEYS, "pf_smoothed": PF_SMOOTHED_KEYS}


class EvaluationError(ValueError):
    """Bad input for the evaluation; the message names the file or field."""


@dataclass
class Series:
    """Per-frame errors of one trajectory, for plots: at the associated frames."""

    trajectory: Trajectory        # the estimate at the associated frames (VO anchored)
    distance_m: np.ndarray        # distance driven along the ground truth at those frames
    errors_m: np.ndarray          # horizontal position error
    heading_errors_deg: np.ndarray


@dataclass
class Evaluation:
    """The result of evaluate_run: metrics.json's content, the per-trajectory Series
    (keyed by vo, pf_online, pf_smoothed, for those that exist) and warnings to print."""

    metrics: dict
    ground_truth: Trajectory
    series: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)


def associate(ref_stamps, est_stamps, max_diff=DEFAULT_MAX_DIFF_S):
    """Index pairs (i_ref, i_est) of nearest stamps with |t_ref - t_est| <= max_diff.

    One to one: when two reference stamps pick the same estimate, the closer one keeps it.
    Both stamp arrays must be sorted (read_tum guarantees it).
    """
    ref, est = np.asarray(ref_stamps, float), np.asarray(est_stamps, float)
    if len(ref) == 0 or len(est) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    right = np.clip(np.searchsorted(est, ref), 0, len(est) - 1)
    left = np.clip(right - 1, 0, len(est) - 1)
    nearest = np.where(np.abs(est[left] - ref) <= np.abs(est[right] - ref), left, right)
    diff = np.abs(est[nearest] - ref)
    candidates = np.nonzero(diff <= max_diff)[0]
    by_diff = candidates[np.argsort(diff[candidates], kind="stable")]
    _, first = np.unique(nearest[by_diff], return_index=True)
    keep = np.sort(by_diff[first])
    return keep, nearest[keep]


def wrap_deg(angle_deg):
    """Angles wrapped to [-180, 180)."""
    return (np.asarray(angle_deg, float) + 180.0) % 360.0 - 180.0


def invert_rigid(t):
    """Inverse of rigid transforms (..., 4, 4), exact up to rounding (R^T, -R^T p)."""
    inv = np.zeros_like(t)
    rt = np.swapaxes(t[..., :3, :3], -1, -2)
    inv[..., :3, :3] = rt
    inv[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, t[..., :3, 3])
    inv[..., 3, 3] = 1.0
    return inv


def convergence_index(errors_m, radius_m=CONVERGENCE_RADIUS_M):
    """First index after which every error is below radius_m; None if the last one is not."""
    above = np.nonzero(np.asarray(errors_m) >= radius_m)[0]
    if len(above) == 0:
        return 0
    return None if above[-1] == len(errors_m) - 1 else int(above[-1] + 1)


def kitti_errors(gt_matrices, est_matrices, lengths=KITTI_LENGTHS_M, step=KITTI_STEP_FRAMES):
    """KITTI odometry metric: (t_err in %, r_err in deg/m), or (None, None) if too short.

    As the KITTI devkit: for each first frame (every `step` frames) and length L, the last
    frame is the first one whose distance along the ground truth exceeds L; the error of
    the relative motion is E = (dT_est)^-1 dT_gt; t_err = |t(E)| / L, r_err = angle(E) / L;
    both averaged over all sub-sequences.
    """
    gt, est = np.asarray(gt_matrices), np.asarray(est_matrices)
    steps = np.linalg.norm(np.diff(gt[:, :3, 3], axis=0), axis=1)
    dist = np.concatenate([[0.0], np.cumsum(steps)])
    t_errs, r_errs = [], []
    for first in range(0, len(gt), step):
        for length in lengths:
            last = int(np.searchsorted(dist, dist[first] + length, side="right"))
            if last >= len(gt):
                continue
            delta_gt = invert_rigid(gt[first]) @ gt[last]
            delta_est = invert_rigid(est[first]) @ est[last]
            error = invert_rigid(delta_est) @ delta_gt
            cos_angle = np.clip(0.5 * (np.trace(error[:3, :3]) - 1.0), -1.0, 1.0)
            r_errs.append(math.acos(cos_angle) / length)
            t_errs.append(np.linalg.norm(error[:3, 3]) / length)
    if not t_errs:
        return None, None
    return 100.0 * float(np.mean(t_errs)), math.degrees(float(np.mean(r_errs)))


def _matched(gt, est, max_diff, name, warnings):
    i, j = associate(gt.stamps, est.stamps, max_diff)
    if len(i) == 0:
        raise EvaluationError(
            f"{est.source}: no pose within {max_diff} s of a ground-truth stamp (ground truth "
            f"{gt.stamps[0]:.3f}..{gt.stamps[-1]:.3f} s, this file "
            f"{est.stamps[0]:.3f}..{est.stamps[-1]:.3f} s): are the clocks the same?")
    if len(i) < 0.95 * len(gt):
        warnings.append(f"{name}: only {len(i)} of {len(gt)} ground-truth frames have a pose "
                        f"within {max_diff} s in {est.source}")
    return i, j


def _series(gt, i, est):
    g = gt.subset(i)
    errors = np.linalg.norm(est.positions[:, :2] - g.positions[:, :2], axis=1)
    heading = wrap_deg(np.degrees(est.yaw - g.yaw))
    return Series(est, gt.distances()[i], errors, heading)


def read_integrity(path):
    """OUT/integrity.csv (a header `stamp,lost,radius95_m,radius99_m`, then one row per pf/pose)
    as arrays (stamps, lost, radius95_m, radius99_m); None when the file does not exist."""
    if not os.path.exists(path):
        return None
    rows = []
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip()
        if header.replace(" ", "") != "stamp,lost,radius95_m,radius99_m":
            raise EvaluationError(f"{path}: the header is {header!r}, not 'stamp,lost,radius95_m,radius99_m'")
        for n, line in enumerate(f, start=2):
            if not line.strip():
                continue
            try:
                stamp, lost, r95, r99 = (float(x) for x in line.split(","))
            except ValueError:
                raise EvaluationError(f"{path}:{n}: not four numbers: {line.strip()!r}") from None
            if not all(math.isfinite(v) for v in (stamp, r95, r99)) or lost not in (0.0, 1.0) or min(r95, r99) < 0:
                raise EvaluationError(f"{path}:{n}: lost must be 0 or 1 and the radii finite and >= 0: {line.strip()!r}")
            rows.append((stamp, lost, r95, r99))
    if not rows:
        raise EvaluationError(f"{path}: no row after the header")
    a = np.array(rows)
    return a[:, 0], a[:, 1] > 0.5, a[:, 2], a[:, 3]


def longest_silent_wrong_s(times, errors_m, lost, bound_m=SILENT_WRONG_M):
    """The longest stretch of time with the error over bound_m while not lost: from its first
    frame to the frame after its last (to its last frame at the end of the drive)."""
    longest, begin = 0.0, None
    bad = (np.asarray(errors_m) > bound_m) & ~np.asarray(lost, dtype=bool)
    for k, b in enumerate(bad):
        if b and begin is None:
            begin = k
        elif not b and begin is not None:
            longest, begin = max(longest, times[k] - times[begin]), None
    if begin is not None:
        longest = max(longest, times[-1] - times[begin])
    return float(longest)


def integrity_figures(series, integrity, max_diff=DEFAULT_MAX_DIFF_S, source="integrity.csv"):
    """The integrity keys of pf_online from its Series and read_integrity's arrays (None: all null)."""
    if integrity is None:
        return {k: None for k in INTEGRITY_KEYS}
    stamps, lost, r95, r99 = integrity
    i, j = associate(series.trajectory.stamps, stamps, max_diff)
    if len(i) == 0:
        raise EvaluationError(f"{source}: no row within {max_diff} s of a stamp of trajectory_pf_online.tum "
                              "(is it from another run?)")
    e = series.errors_m[i]
    return {
        "radius95_exceed_pct": float(100.0 * np.mean(e > r95[j])),
        "radius99_exceed_pct": float(100.0 * np.mean(e > r99[j])),
        "lost_pct": float(100.0 * np.mean(lost[j])),
        "silent_wrong_s": longest_silent_wrong_s(series.trajectory.stamps[i], e, lost[j]),
        "radius95_median_m": float(np.median(r95[j])),
    }


def _pf_figures(s, start, converged_after_s=None, online=True):
    e, h = s.errors_m[start:], np.abs(s.heading_errors_deg[start:])
    block = {
        "ate_rmse_m": float(np.sqrt(np.mean(e ** 2))),
        "max_error_m": float(np.max(e)),
        "p95_error_m": float(np.percentile(e, 95)),
        "final_error_m": float(e[-1]),
        "heading_rmse_deg": float(np.sqrt(np.mean(h ** 2))),
        "heading_max_deg": float(np.max(h)),
    }
    if online:
        block["converged_after_s"] = converged_after_s
        block.update({k: None for k in INTEGRITY_KEYS})  # evaluate_run fills them from integrity.csv
    return block


def pf_metrics(gt, est, init, name="pf_online", start_after_s=None, max_diff=DEFAULT_MAX_DIFF_S):
    """The metrics block of a PF trajectory, its Series, and warnings.

    start_after_s: with init "global", count the figures from the first frame at or after
    this time (from the first ground-truth stamp) instead of this trajectory's own
    convergence; pf_smoothed passes the online filter's converged_after_s.
    """
    warnings = []
    i, j = _matched(gt, est, max_diff, name, warnings)
    s = _series(gt, i, est.subset(j))
    times = gt.stamps[i] - gt.stamps[0]
    k = convergence_index(s.errors_m)
    converged_after_s = None if k is None else float(times[k])
    if k is None:
        warnings.append(f"{name}: never converged (the error is not below {CONVERGENCE_RADIUS_M:g} m "
                        f"at the end; final {s.errors_m[-1]:.1f} m); figures over all frames")
    if init == "known":
        start = 0
    elif start_after_s is not None:
        start = min(int(np.searchsorted(times, start_after_s - 1e-9)), len(times) - 1)
    else:
        start = 0 if k is None else k
    block = _pf_figures(s, start, converged_after_s, online=(name == "pf_online"))
    return block, s, warnings


def vo_metrics(gt, vo, lost_frames=0, max_diff=DEFAULT_MAX_DIFF_S):
    """The VO metrics block (anchored at the true start pose), its Series, and warnings."""
    warnings = []
    i, j = _matched(gt, vo, max_diff, "vo", warnings)
    gt_m, vo_m = gt.matrices()[i], vo.subset(j).matrices()
    anchor = gt_m[0] @ invert_rigid(vo_m[0])
    anchored = Trajectory.from_matrices(vo.stamps[j], anchor[None] @ vo_m, vo.source)
    s = _series(gt, i, anchored)
    t_err, r_err = kitti_errors(gt_m, anchored.matrices())
    if t_err is None:
        warnings.append(f"vo: the drive is shorter than {KITTI_LENGTHS_M[0]:g} m: no KITTI figures")
    block = {
        "ate_rmse_m": float(np.sqrt(np.mean(s.errors_m ** 2))),
        "max_error_m": float(np.max(s.errors_m)),
        "final_error_m": float(s.errors_m[-1]),
        "kitti_t_err_pct": t_err,
        "kitti_r_err_deg_per_m": r_err,
        "lost_frames": int(lost_frames),
    }
    return block, s, warnings


def null_block(name):
    return {k: None for k in BLOCK_KEYS[name]}


def _read_json(path):
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, UnicodeDecodeError) as e:
        raise EvaluationError(f"{path}: cannot read: {e}") from None
    except json.JSONDecodeError as e:
        raise EvaluationError(f"{path}: not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise EvaluationError(f"{path}: expected a JSON object at the top level")
    return data


def read_init(results, init=None):
    """The init mode: the argument, else OUT/run.json's "init", else "known"."""
    if init is None:
        path = os.path.join(results, "run.json")
        init = _read_json(path).get("init", "known") if os.path.exists(path) else "known"
        where = f"{path}: field 'init'"
    else:
        where = "--init"
    if init not in INIT_MODES:
        raise EvaluationError(f"{where}: must be one of {', '.join(INIT_MODES)}, not {init!r}")
    return init


def read_lost_frames(path):
    """Number of distinct stamps listed in a vo_lost.txt file (0 if it does not exist)."""
    if not os.path.exists(path):
        return 0
    stamps = set()
    try:
        with open(path, encoding="utf-8") as f:
            lines = f.readlines()
    except (OSError, UnicodeDecodeError) as e:
        raise EvaluationError(f"{path}: cannot read: {e}") from None
    for number, line in enumerate(lines, start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        try:
            stamp = float(text)
        except ValueError:
            raise EvaluationError(f"{path}:{number}: expected one stamp in seconds, found '{text}'") from None
        if not math.isfinite(stamp):
            raise EvaluationError(f"{path}:{number}: the stamp is not finite")
        stamps.add(stamp)
    return len(stamps)


def read_runtime(path, drive_duration_s):
    """The runtime block from OUT/timing.json (nulls for what is absent).

    realtime_factor is the drive's duration over the wall time; when timing.json has
    wall_s but no realtime_factor, it is computed from the ground truth's duration.
    """
    block = null_block_runtime()
    if not os.path.exists(path):
        return block
    data = _read_json(path)
    for key in RUNTIME_KEYS:
        value = data.get(key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or value < 0:
            raise EvaluationError(f"{path}: field '{key}' must be a non-negative number, not {value!r}")
        if key == "dropped_frames" and value != int(value):
            raise EvaluationError(f"{path}: field 'dropped_frames' must be an integer, not {value!r}")
        block[key] = int(value) if key == "dropped_frames" else float(value)
    if block["realtime_factor"] is None and block["wall_s"]:
        block["realtime_factor"] = drive_duration_s / block["wall_s"]
    return block


def null_block_runtime():
    return {k: None for k in RUNTIME_KEYS}


def _read_trajectories(results, warnings):
    found = {}
    for name in TRAJECTORY_NAMES:
        path = os.path.join(results, f"trajectory_{name}.tum")
        if os.path.exists(path):
            found[name] = read_tum(path)
        else:
            warnings.append(f"{name}: {path} does not exist; its figures are null")
    if not found:
        raise EvaluationError(f"{results}: no trajectory at all (expected one of "
                              + ", ".join(f"trajectory_{n}.tum" for n in TRAJECTORY_NAMES) + ")")
    return found


def evaluate_run(dataset, results, init=None, max_diff=DEFAULT_MAX_DIFF_S):
    """Computes metrics.json's content for a dataset and a results folder (DESIGN §4).

    Raises EvaluationError or TumError (both ValueErrors naming the file) on bad input.
    """
    for folder, what in ((dataset, "dataset"), (results, "results")):
        if not os.path.isdir(folder):
            raise EvaluationError(f"{folder}: the {what} folder does not exist")
    gt_path = os.path.join(dataset, "ground_truth.tum")
    if not os.path.exists(gt_path):
        raise EvaluationError(f"{gt_path}: no ground truth (the dataset has no ground_truth.tum)")
    gt = read_tum(gt_path)
    init = read_init(results, init)
    warnings = []
    trajectories = _read_trajectories(results, warnings)
    metrics = {
        "dataset": os.path.basename(os.path.normpath(os.path.abspath(dataset))),
        "frames": len(gt),
        "distance_m": float(gt.distances()[-1]),
        "init": init,
        "vo": null_block("vo"),
        "pf_online": null_block("pf_online"),
        "pf_smoothed": null_block("pf_smoothed"),
        "runtime": read_runtime(os.path.join(results, "timing.json"), gt.stamps[-1] - gt.stamps[0]),
    }
    ev = Evaluation(metrics, gt, warnings=warnings)
    if "vo" in trajectories:
        lost = read_lost_frames(os.path.join(results, "vo_lost.txt"))
        metrics["vo"], ev.series["vo"], w = vo_metrics(gt, trajectories["vo"], lost, max_diff)
        warnings.extend(w)
    converged = None
    if "pf_online" in trajectories:
        metrics["pf_online"], ev.series["pf_online"], w = pf_metrics(
            gt, trajectories["pf_online"], init, "pf_online", max_diff=max_diff)
        warnings.extend(w)
        integrity_path = os.path.join(results, "integrity.csv")
        metrics["pf_online"].update(integrity_figures(ev.series["pf_online"], read_integrity(integrity_path),
                                                      max_diff, integrity_path))
        # A filter that never converged counts the smoothed figures from frame 0 too.
        converged = metrics["pf_online"]["converged_after_s"] or 0.0
    if "pf_smoothed" in trajectories:
        metrics["pf_smoothed"], ev.series["pf_smoothed"], w = pf_metrics(
            gt, trajectories["pf_smoothed"], init, "pf_smoothed", converged, max_diff)
        # Its own never-converged warning matters only when there is no online estimate.
        warnings.extend(x for x in w if converged is None or "never converged" not in x)
    return ev


def write_metrics(path, metrics):
    """Writes metrics.json atomically; NaN is refused (JSON has none; None becomes null)."""
    atomic_write_text(path, json.dumps(metrics, indent=2, allow_nan=False) + "\n")


__all__ = ["associate", "wrap_deg", "convergence_index", "kitti_errors", "pf_metrics", "vo_metrics",
           "evaluate_run", "write_metrics", "read_init", "read_integrity", "integrity_figures",
           "longest_silent_wrong_s", "read_runtime", "read_lost_frames",
           "EvaluationError", "TumError", "Evaluation", "Series"]
