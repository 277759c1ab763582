#!/usr/bin/python3
"""e2e.json from the localize runs of bench/e2e.sh (DESIGN §9).

  e2e_collect.py --runs RUNS_DIR --out e2e.json KEY [KEY ...]

Each KEY names a run folder RUNS_DIR/KEY holding metrics.json and timing.json. Its entry is
the metrics.json, with the runtime figures (wall_s, realtime_factor, dropped_frames) taken
from timing.json where metrics.json has none. The keys of E2E_KEYS that were not run (QUICK)
are null. A missing or unreadable file stops it with a message naming the file.
"""
import argparse
import json
import os
import sys

E2E_KEYS = ('demo', 'paper_2km_lockstep', 'paper_2km_rate1', 'global_demo')
RUNTIME_KEYS = ('wall_s', 'realtime_factor', 'dropped_frames')


class CollectError(ValueError):
    pass


def _read(path):
    try:
        with open(path, encoding='utf-8') as f:
            return json.load(f)
    except OSError as e:
        raise CollectError('%s: cannot read: %s' % (path, e.strerror or e)) from None
    except ValueError as e:
        raise CollectError('%s: not valid JSON: %s' % (path, e)) from None


def run_metrics(folder):
    """The METRICS of one run: metrics.json, its runtime completed from timing.json."""
    metrics = _read(os.path.join(folder, 'metrics.json'))
    timing = _read(os.path.join(folder, 'timing.json'))
    runtime = dict(metrics.get('runtime') or {})
    for key in RUNTIME_KEYS:
        if runtime.get(key) is None and timing.get(key) is not None:
            runtime[key] = timing[key]
    metrics['runtime'] = runtime
    return metrics


def collect(runs, keys):
    unknown = [k for k in keys if k not in E2E_KEYS]
    if unknown:
        raise CollectError('unknown run key(s) %s (known: %s)' % (', '.join(unknown), ', '.join(E2E_KEYS)))
    return {key: run_metrics(os.path.join(runs, key)) if key in keys else None for key in E2E_KEYS}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', required=True)
    p.add_argument('--out', required=True)
    p.add_argument('keys', nargs='+')
    args = p.parse_args(argv)
    try:
        result = collect(args.runs, args.keys)
    except CollectError as e:
        print('e2e_collect: %s' % e, file=sys.stderr)
        return 2
    tmp = args.out + '.tmp'
    with open(tmp, 'w', encoding='utf-8') as f:
        json.dump(result, f, indent=1)
    os.replace(tmp, args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
