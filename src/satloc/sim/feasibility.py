"""What a drive asks of a car, measured on its ground truth (issue 24).

Every figure is taken over 0.5 s windows (the window a car's dynamics and a VO front end
live on): a single frame's yaw step says little, but a car cannot sustain more than its
limits for half a second. Per frame step k (between poses k and k + 1):

    speed v_k = |p_k+1 - p_k| / dt_k (3-D)      yaw rate w_k = (yaw_k+1 - yaw_k) / dt_k

A window is a run of m consecutive steps with m = round(0.5 s / median dt) (at least 1);
its yaw rate is the mean of w_k over the window (the yaw change over 0.5 s), its lateral
acceleration the mean of v_k * w_k (centripetal: the simulated car does not slide, so
its yaw is its course), its speed the distance driven over the window's duration, and its
longitudinal acceleration the change of that speed from one window to the next, m steps
on. The turning radius of a window is its speed over its yaw rate, taken only where the
car drives faster than 1 m/s (a car standing or creeping turns its wheels, not its body).
"""
import json
import math
import os

import numpy as np

WINDOW_S = 0.5
KEYS = ('frames', 'distance_m', 'duration_s', 'max_yaw_rate_deg_s', 'max_lateral_acc_mps2', 'max_accel_mps2',
        'max_decel_mps2', 'max_speed_kph', 'min_turn_radius_m')


def _window_mean(values, weights, m):
    """Weighted means of `values` over every run of m consecutive entries."""
    cv = np.concatenate([[0.0], np.cumsum(values * weights)])
    cw = np.concatenate([[0.0], np.cumsum(weights)])
    return (cv[m:] - cv[:-m]) / np.maximum(cw[m:] - cw[:-m], 1e-12)


def drive_stats(times, xyz, yaw):
    """The feasibility figures (dict of KEYS) of poses at `times` (s), positions `xyz`
    (N x 3 or N x 2, metres) and yaw (radians). min_turn_radius_m is None when the car never
    turns at speed (a straight line)."""
    t = np.asarray(times, float).reshape(-1)
    p = np.asarray(xyz, float).reshape(len(t), -1)
    psi = np.unwrap(np.asarray(yaw, float).reshape(-1))
    stats = {'frames': int(len(t)), 'distance_m': 0.0, 'duration_s': float(t[-1] - t[0]) if len(t) else 0.0,
             'max_yaw_rate_deg_s': 0.0, 'max_lateral_acc_mps2': 0.0, 'max_accel_mps2': 0.0,
             'max_decel_mps2': 0.0, 'max_speed_kph': 0.0, 'min_turn_radius_m': None}
    if len(t) < 2:
        return stats
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise ValueError('drive_stats: the times must increase strictly')
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    v, w = step / dt, np.diff(psi) / dt
    m = max(1, min(len(dt), int(round(WINDOW_S / float(np.median(dt))))))
    yaw_rate = _window_mean(w, dt, m)
    lateral = _window_mean(v * w, dt, m)
    speed = _window_mean(v, dt, m)
    span = np.concatenate([[0.0], np.cumsum(dt)])
    span = span[m:] - span[:-m]
    stats['distance_m'] = float(np.sum(step))
    stats['max_yaw_rate_deg_s'] = float(math.degrees(np.max(np.abs(yaw_rate))))
    stats['max_lateral_acc_mps2'] = float(np.max(np.abs(lateral)))
    stats['max_speed_kph'] = float(3.6 * np.max(speed))
    if len(speed) > m:
        acc = (speed[m:] - speed[:-m]) / span[:-m]
        stats['max_accel_mps2'] = float(max(0.0, np.max(acc)))
        stats['max_decel_mps2'] = float(max(0.0, -np.min(acc)))
    moving = (speed > 1.0) & (np.abs(yaw_rate) > 1e-9)
    if np.any(moving):
        stats['min_turn_radius_m'] = float(np.min(speed[moving] / np.abs(yaw_rate[moving])))
    return stats


def ground_truth_stats(dataset_dir):
    """drive_stats of DATASET/ground_truth.tum."""
    from satloc.tum import read_tum
    traj = read_tum(os.path.join(dataset_dir, 'ground_truth.tum'))
    return drive_stats(traj.stamps, traj.positions, traj.yaw)


def write_stats(path, stats):
    with open(path, 'w') as f:
        json.dump({k: stats[k] for k in KEYS}, f, indent=1)
        f.write('\n')
