#!/usr/bin/python3
"""The summary table of make demo: the run's figures (OUT/metrics.json, OUT/timing.json) and
the time of each step. Usage: demo_summary.py OUT [STEP_LINE ...]"""
import json
import os
import sys


def fmt(value, digits=2):
    return '-' if value is None else ('%.*f' % (digits, value))


def table(metrics, timing, steps):
    vo, pf, sm, rt = metrics['vo'], metrics['pf_online'], metrics['pf_smoothed'], metrics['runtime']
    rows = ['%-26s %s' % ('dataset', '%s: %d frames, %.0f m, init %s' % (
                metrics['dataset'], metrics['frames'], metrics['distance_m'], metrics['init'])),
            '%-26s %10s %10s %10s' % ('error (m)', 'ATE rmse', 'max', 'final')]
    for name, block in (('vo', vo), ('pf_online', pf), ('pf_smoothed', sm)):
        rows.append('%-26s %10s %10s %10s' % (name, fmt(block['ate_rmse_m']), fmt(block['max_error_m']),
                                              fmt(block['final_error_m'])))
    rows.append('%-26s %s %%, lost frames %s' % ('vo KITTI t_err', fmt(vo['kitti_t_err_pct']), vo['lost_frames']))
    rows.append('%-26s %s s, realtime factor %s, dropped frames %s' % (
        'runtime', fmt(rt['wall_s'], 1), fmt(rt['realtime_factor']), rt['dropped_frames']))
    for node, stats in sorted(timing.get('nodes', {}).items()):
        rows.append('%-26s median %s ms, p95 %s ms' % (node, fmt(stats['ms_median'], 1), fmt(stats['ms_p95'], 1)))
    for topic, stats in sorted(timing.get('latency', {}).items()):
        rows.append('%-26s median %s ms, p95 %s ms' % ('latency ' + topic, fmt(stats['ms_median'], 1),
                                                       fmt(stats['ms_p95'], 1)))
    rows += ['', 'steps'] + ['  ' + s for s in steps]
    return '\n'.join(rows)


def main(argv):
    if not argv:
        print('usage: demo_summary.py OUT [STEP_LINE ...]', file=sys.stderr)
        return 2
    out = argv[0]
    try:
        with open(os.path.join(out, 'metrics.json'), encoding='utf-8') as f:
            metrics = json.load(f)
        with open(os.path.join(out, 'timing.json'), encoding='utf-8') as f:
            timing = json.load(f)
    except (OSError, ValueError) as e:
        print('demo_summary: %s: %s' % (out, e), file=sys.stderr)
        return 2
    print(table(metrics, timing, argv[1:]))
    print('\nresults: %s (metrics.json, timing.json, trajectory.png, error.png, the three TUM files)' % out)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
