"""How a world sweep judges a run, and its summary (DESIGN §9 worlds.json, issue 12).

A run's figures W = {ate_rmse_m, max_error_m, heading_max_deg, converged_after_s, success}
are computed here from OUT/trajectory_pf_online.tum against DATASET/ground_truth.tum (the
association and the convergence rule of satloc.evaluation), over the window that `success`
judges, not taken from metrics.json:
- known start: the frames from KNOWN_GRACE_S (10 s) on, because metrics.json counts a known
  start's max from frame 0, where the filter's start transient is; success is
  max error <= 5 m and heading max <= 3 deg in that window;
- global start: the frames from converged_after_s on (as metrics.json); success is
  converged within 60 s and a max error <= 5 m after it (its run covers the first
  runner.GLOBAL_WINDOW_S of the drive).
converged_after_s is, for both, the first time after which the error stays below 5 m
(DESIGN §4). A run with no trajectory (a failed localize) has null figures and fails.
"""
import math

import numpy as np

from satloc.evaluation import CONVERGENCE_RADIUS_M, associate, convergence_index, wrap_deg

KNOWN_GRACE_S = 10.0
MAX_ERROR_M = 5.0
HEADING_MAX_DEG = 3.0
GLOBAL_CONVERGE_S = 60.0
W_KEYS = ('ate_rmse_m', 'max_error_m', 'heading_max_deg', 'converged_after_s', 'success')


# metrics.json's integrity figures of pf_online (issue 13), kept per run in the sweep.
INTEGRITY_KEYS = ('radius95_exceed_pct', 'radius99_exceed_pct', 'lost_pct', 'silent_wrong_s', 'radius95_median_m')


def integrity_of(metrics):
    """The integrity figures of a run's metrics.json (None for each without it)."""
    pf = (metrics or {}).get('pf_online') or {}
    return {k: pf.get(k) for k in INTEGRITY_KEYS}


def integrity_summary(worlds):
    """Over the known-start runs: the worst silent_wrong_s and exceedances, and the medians of
    radius95 and of the share lost (None where no run has the figure)."""
    runs = [(w.get('integrity') or {}).get('known') or {} for w in worlds]

    def values(key):
        return [r[key] for r in runs if r.get(key) is not None]
    worst = lambda key: max(values(key)) if values(key) else None  # noqa: E731
    return {'silent_wrong_s_max': worst('silent_wrong_s'), 'radius95_exceed_pct_max': worst('radius95_exceed_pct'),
            'radius99_exceed_pct_max': worst('radius99_exceed_pct'),
            'radius95_median_m_p50': _pct(values('radius95_median_m'), 50), 'lost_pct_p50': _pct(values('lost_pct'), 50)}


def failed_run():
    return {'ate_rmse_m': None, 'max_error_m': None, 'heading_max_deg': None, 'converged_after_s': None,
            'success': False, 'where': None}


def errors_along(gt, est):
    """(times from the first ground-truth stamp, distance along it, x-y error, |heading error|)
    at the associated frames."""
    i, j = associate(gt.stamps, est.stamps)
    if len(i) == 0:
        raise ValueError('%s: no pose within 0.02 s of a ground-truth stamp' % est.source)
    err = np.linalg.norm(est.positions[j, :2] - gt.positions[i, :2], axis=1)
    heading = np.abs(wrap_deg(np.degrees(est.yaw[j] - gt.yaw[i])))
    return gt.stamps[i] - gt.stamps[0], gt.distances()[i], err, heading, gt.positions[i, :2]


def run_figures(gt, est, init):
    """W of one run (plus 'where': the time, distance and map position of its max error)."""
    t, dist, err, heading, xy = errors_along(gt, est)
    k = convergence_index(err, CONVERGENCE_RADIUS_M)
    converged = None if k is None else float(t[k])
    if init == 'known':
        start = int(np.searchsorted(t, KNOWN_GRACE_S - 1e-9))
    else:
        start = len(t) if k is None else k
    w = failed_run()
    w['converged_after_s'] = converged
    if start >= len(t):   # a drive shorter than the grace, or a filter that never converged
        return w
    e, h = err[start:], heading[start:]
    worst = start + int(np.argmax(e))
    w.update(ate_rmse_m=float(np.sqrt(np.mean(e ** 2))), max_error_m=float(np.max(e)),
             heading_max_deg=float(np.max(h)),
             where={'t_s': float(t[worst]), 'distance_m': float(dist[worst]),
                    'x': float(xy[worst, 0]), 'y': float(xy[worst, 1])})
    if init == 'known':
        w['success'] = bool(w['max_error_m'] <= MAX_ERROR_M and w['heading_max_deg'] <= HEADING_MAX_DEG)
    else:
        w['success'] = bool(converged <= GLOBAL_CONVERGE_S and w['max_error_m'] <= MAX_ERROR_M)
    return w


def _pct(values, q):
    v = [x for x in values if x is not None]
    return float(np.percentile(v, q)) if v else None


# Not "standing out" at an end of their range: directions (circular) and the few loop counts.
NOT_EXTREME = ('lighting.sun_azimuth_deg', 'satellite.sun_azimuth_deg', 'route.loops')


def standout(params, ranges, top=4):
    """The drawn numeric parameters nearest an end of their range, as 'key value (low|high)'."""
    marks = []
    for key, (low, high) in ranges.items():
        value = params.get(key)
        if key in NOT_EXTREME or value is None or isinstance(value, bool) or high <= low:
            continue
        q = (value - low) / float(high - low)
        if q <= 0.1 or q >= 0.9:
            marks.append((abs(q - 0.5), '%s %g (%s)' % (key, value, 'low' if q <= 0.1 else 'high')))
    return [m for _, m in sorted(marks, reverse=True)[:top]]


def _why_global(run):
    """How a failed global start failed: never converged, late, or off after converging."""
    if run.get('converged_after_s') is None:
        return 'global start: never converged'
    if run['converged_after_s'] > GLOBAL_CONVERGE_S:
        return 'global start: converged after %.0f s' % run['converged_after_s']
    return 'global start: max %.1f m after converging at %.0f s' % (run['max_error_m'], run['converged_after_s'])


def why(world, ranges):
    """A line on why a world is bad: its error, where, and what stands out in its draw."""
    p = world.get('params') or {}
    what = '%s, %s camera at %s Hz, %s km/h' % (p.get('style'), p.get('camera.preset'), p.get('route.rate_hz'),
                                                 '-'.join(str(p.get('route.speed_kph.' + k)) for k in
                                                          ('min', 'mean', 'max')))
    if world.get('error'):
        return '%s (%s)' % (world['error'], what)
    known = world.get('known') or {}
    parts = []
    if known.get('max_error_m') is None:
        parts.append('no figures after %g s of the known start' % KNOWN_GRACE_S)
    else:
        where = known.get('where') or {}
        parts.append('known start: max %.1f m at %.0f m (t %.0f s), ATE %.2f m, heading max %.1f deg'
                     % (known['max_error_m'], where.get('distance_m', math.nan), where.get('t_s', math.nan),
                        known['ate_rmse_m'], known['heading_max_deg']))
    glob = world.get('global')
    if glob is not None and not glob.get('success'):
        parts.append(_why_global(glob))
    if world.get('vo_t_err_pct') is not None:
        parts.append('VO %.2f %%' % world['vo_t_err_pct'])
    stand = standout(p, ranges)
    return '; '.join(parts) + '; %s%s' % (what, ('; stands out: ' + ', '.join(stand)) if stand else '')


def badness(world):
    """Sort key, worst first: a world that failed to run, then by its known run's max error."""
    if world.get('error'):
        return (2, 0.0)
    m = (world.get('known') or {}).get('max_error_m')
    return (1, 0.0) if m is None else (0, float(m))


def summary(worlds, ranges, worst=3):
    """worlds.json's summary of the per-world entries (each with known and global W)."""
    known = [w.get('known') or failed_run() for w in worlds]
    runs_global = [w['global'] for w in worlds if w.get('global') is not None]
    ranked = sorted(worlds, key=badness, reverse=True)
    return {
        'known_success_pct': 100.0 * sum(bool(k['success']) for k in known) / len(worlds) if worlds else None,
        'global_success_pct': (100.0 * sum(bool(g['success']) for g in runs_global) / len(runs_global)
                               if runs_global else None),
        'ate_p50_m': _pct([k['ate_rmse_m'] for k in known], 50),
        'ate_p90_m': _pct([k['ate_rmse_m'] for k in known], 90),
        'max_p50_m': _pct([k['max_error_m'] for k in known], 50),   # the worlds issue asks for it; not in DESIGN §9
        'max_p90_m': _pct([k['max_error_m'] for k in known], 90),
        'worst': [{'name': w['name'], 'why': why(w, ranges)} for w in ranked[:worst]],
        'integrity': integrity_summary(worlds),   # issue 13; not in DESIGN §9
    }
