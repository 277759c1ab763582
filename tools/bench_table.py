#!/usr/bin/python3
"""One table of every benchmark result (results/bench/*.json, DESIGN §9), with the bound that
an issue sets for a figure beside it and whether the figure meets it.

  tools/bench_table.py [RESULTS_DIR]     (default results/bench)

Every numeric figure of a file is a row (nested keys joined with dots), but for e2e.json,
whose entries are whole metrics.json files, where only KEY_FIGURES are shown, plus two derived
rows: paper_2km_rate1's dropped frames as a share of its frames, and its ATE over lockstep's.
A figure that is null (not measured) shows as "-", an e2e run that was not made (QUICK) as one
"(not run)" row. A file that is not
valid JSON is named in its row. Exits 0: the table reports, it does not judge the run.
"""
import fnmatch
import glob
import json
import os
import sys

# (file stem, figure pattern) -> (operator, bound, where the bound comes from)
BOUNDS = {
    ('sim', 'pairs_per_s_1024x768'): ('>=', 10, 'issue 3'),
    ('sim', 'paper_2km_generate_s'): ('<=', 300, 'issue 3'),
    ('maps', 'stitch.median_err_px'): ('<=', 0.5, 'issue 4'),
    ('maps', 'stitch.max_err_px'): ('<=', 1.5, 'issue 4'),
    ('maps', 'load_cached_s'): ('<=', 5, 'issue 4'),
    ('maps', 'peak_rss_mb'): ('<=', 1024, 'issue 27 (issue 4: 1536)'),
    ('stereo', 'sim.mr_sgbm.density_road_pct'): ('>=', 95, 'issue 5'),
    ('stereo', 'sim.mr_sgbm.bad3_pct'): ('<=', 5, 'issue 5'),
    # The bound is for a 1024x768 frame: the simulated frames and the resized timing pair,
    # not the full-size Middlebury and KITTI images (1282x1110, 1242x375).
    ('stereo', 'sim.mr_sgbm.ms_median'): ('<=', 100, 'issue 5 (1024x768)'),
    ('stereo', 'timing_1024x768.mr_sgbm_ms_median'): ('<=', 100, 'issue 5 (1024x768)'),
    ('stereo', 'kitti06.ground_tilt_deg'): ('<=', 3, 'issue 5'),
    ('stereo', 'side_by_side.speedup_vs_sgbm3way_full'): ('>=', 3, 'issue 27'),
    ('stereo', 'kitti06.ground_height_m'): ('in', (1.55, 1.75), 'issue 5'),
    ('vo', 'paper_2km.kitti_t_err_pct'): ('<=', 2.0, 'issue 6'),
    ('vo', 'paper_2km.kitti_r_err_deg_per_m'): ('<=', 0.010, 'issue 6'),
    ('vo', 'paper_2km.lost_frames'): ('<=', 0, 'issue 6'),
    ('vo', 'urban.kitti_t_err_pct'): ('<=', 3.0, 'issue 6'),
    ('vo', 'traffic_ratio'): ('<=', 1.5, 'issue 6'),
    ('vo', 'paper_2km.ms_median'): ('<=', 10, 'issue 27 (1024x768)'),
    ('vo', '*.ms_median'): ('<=', 40, 'issue 6'),
    ('topview', 'flat.pointcloud.align_err_px'): ('<=', 1, 'issue 7'),
    ('topview', '*.pointcloud.coverage_pct'): ('>=', 90, 'issue 7'),
    ('topview', '*.pointcloud.ms_median'): ('<=', 10, 'issue 7'),
    ('pf', 'ms_median_2000'): ('<=', 20, 'issue 8'),
    ('pf', 'ms_median_global'): ('<=', 200, 'issue 8'),
    ('pf', 'particles_global'): ('>=', 50000, 'issue 8'),
    ('mapping', 'size_ratio_pct'): ('<=', 2, 'issue 9'),
    ('mapping', 'occupied_kept_pct'): ('>=', 95, 'issue 9'),
    ('mapping', 'ground_rms_m'): ('<=', 0.05, 'issue 9'),
    ('mapping', 'overlay_dynamic_pct'): ('<=', 1, 'issue 9'),
    ('mapping', 'peak_rss_mb'): ('<=', 2048, 'issue 9'),
    ('mapping', 'ms_median'): ('<=', 20, 'issue 9'),
    ('e2e', 'paper_2km_*.pf_online.max_error_m'): ('<=', 5, 'issue 8'),
    ('e2e', 'paper_2km_*.pf_online.ate_rmse_m'): ('<=', 2, 'issue 8'),
    ('e2e', 'paper_2km_*.pf_online.heading_max_deg'): ('<=', 2, 'issue 8'),
    ('e2e', 'paper_2km_*.pf_smoothed.ate_rmse_m'): ('<=', 1.5, 'issue 8'),
    ('e2e', 'global_*.pf_online.converged_after_s'): ('<=', 60, 'issue 8'),
    ('e2e', 'paper_2km_lockstep.runtime.realtime_factor'): ('>=', 1.0, 'issue 10'),
    ('chain_profile', 'nodelets.total_ms_per_frame'): ('<=', 60, 'issue 27'),
    ('e2e', 'paper_2km_rate1.runtime.dropped_pct'): ('<=', 2, 'issue 10'),
    ('e2e', 'paper_2km_rate1.pf_online.ate_rmse_over_lockstep'): ('<=', 1.2, 'issue 10'),
}
KEY_FIGURES = ('frames', 'distance_m', 'pf_online.ate_rmse_m', 'pf_online.max_error_m', 'pf_online.final_error_m',
               'pf_online.heading_max_deg', 'pf_online.converged_after_s', 'pf_smoothed.ate_rmse_m',
               'vo.kitti_t_err_pct', 'vo.lost_frames', 'runtime.wall_s', 'runtime.realtime_factor',
               'runtime.dropped_frames')


def leaves(value, prefix=''):
    """(dotted key, value) of every number or null under value (bools and strings left out)."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield from leaves(item, '%s.%s' % (prefix, key) if prefix else str(key))
    elif value is None or (isinstance(value, (int, float)) and not isinstance(value, bool)):
        yield prefix, value


def _get(tree, dotted):
    for key in dotted.split('.'):
        if not isinstance(tree, dict) or key not in tree:
            return None
        tree = tree[key]
    return tree


def e2e_rows(data):
    """The key figures of each run of e2e.json, and the two derived ones."""
    rows = []
    for run, metrics in data.items():
        if not metrics:
            rows.append(('%s (not run)' % run, None))  # QUICK, or a run left out
            continue
        for figure in KEY_FIGURES:
            rows.append(('%s.%s' % (run, figure), _get(metrics, figure)))
    rate1, lockstep = data.get('paper_2km_rate1'), data.get('paper_2km_lockstep')
    dropped, frames = _get(rate1, 'runtime.dropped_frames'), _get(rate1, 'frames')
    rows.append(('paper_2km_rate1.runtime.dropped_pct', 100.0 * dropped / frames if dropped is not None and frames
                 else None))
    a, b = _get(rate1, 'pf_online.ate_rmse_m'), _get(lockstep, 'pf_online.ate_rmse_m')
    rows.append(('paper_2km_rate1.pf_online.ate_rmse_over_lockstep', a / b if a is not None and b else None))
    return rows


def bound_of(stem, figure):
    for (s, pattern), bound in BOUNDS.items():
        if s == stem and fnmatch.fnmatchcase(figure, pattern):
            return bound
    return None


def verdict(value, bound):
    if bound is None or value is None:
        return ''
    op, limit, _ = bound
    ok = {'<=': lambda: value <= limit, '>=': lambda: value >= limit,
          'in': lambda: limit[0] <= value <= limit[1]}[op]()
    return 'ok' if ok else 'NOT MET'


def _fmt(value):
    if value is None:
        return '-'
    if isinstance(value, int) or float(value).is_integer() and abs(value) >= 100:
        return '%d' % value
    return '%.4g' % value


def _bound_text(bound):
    if bound is None:
        return ''
    op, limit, source = bound
    text = '%g..%g' % limit if op == 'in' else '%s %g' % (op, limit)
    return '%s (%s)' % (text, source)


def table(results):
    lines = ['%-14s %-52s %12s  %-26s %s' % ('file', 'figure', 'value', 'bound', '')]
    for path in sorted(glob.glob(os.path.join(results, '*.json'))):
        name = os.path.basename(path)
        stem = name[:-len('.json')]
        try:
            with open(path, encoding='utf-8') as f:
                data = json.load(f)
        except (OSError, ValueError) as e:
            lines.append('%-14s (unreadable: %s)' % (name, e))
            continue
        rows = e2e_rows(data) if stem == 'e2e' and isinstance(data, dict) else list(leaves(data))
        for figure, value in rows:
            bound = bound_of(stem, figure)
            lines.append('%-14s %-52s %12s  %-26s %s' % (name, figure, _fmt(value), _bound_text(bound),
                                                         verdict(value, bound)))
    return '\n'.join(lines)


def main(argv):
    results = argv[1] if len(argv) > 1 else 'results/bench'
    if not os.path.isdir(results):
        print('bench_table: no folder %s' % results, file=sys.stderr)
        return 2
    print(table(results))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
