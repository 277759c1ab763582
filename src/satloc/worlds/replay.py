"""Judges a change of the particle filter alone on every world of a finished sweep, in minutes:

    python3 -m satloc.worlds.replay --sweep results/bench/worlds/1 --out OUT [--set NAME=VALUE ...]
                                    [--config OVERRIDES.yaml] [--jobs K] [--only NAME ...]

Each world's runs of the sweep recorded pf_localizer's inputs (runs/<world>/<init>/pf_inputs.bag:
vo/odometry, topview/features and the map layers; localize --record-pf-inputs). The filter is
replayed on them (bench/pf_replay.py, config/pf_localizer.yaml with the overrides: the YAML's
pf_localizer section first, then each --set) and judged as the sweep judges (satloc.worlds.
judge). What the filter does not read (stereo, VO, the top view) is not replayed: a change there
needs the whole sweep.

The replay gives the node's trajectories and integrity.csv byte for byte (the same core on the
same inputs in the same order: test_localize_chain.py checks it), so the sweep's own figures are
the baseline of a change made on the sweep's commit. Another commit may have changed the filter
itself: then (and with --baseline yes) the baseline is replayed too, without overrides, into
OUT/baseline. OUT/replay.json's summary holds the change (`replayed`), the baseline replayed
(`baseline`, or null) and the sweep's own figures (`sweep`), each as worlds.json's summary, and
the worlds' entries beside each other.
"""
import argparse
import glob
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

from satloc.worlds import judge

PF_REPLAY = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', '..', 'bench', 'pf_replay.py')


class ReplayError(Exception):
    """A sweep folder or an overrides file that cannot be replayed (the message says why)."""


def overrides(config_path, sets):
    """--set NAME=VALUE items after the pf_localizer section of an overrides YAML, as --set items."""
    items = []
    if config_path:
        import yaml
        try:
            with open(config_path, encoding='utf-8') as f:
                doc = yaml.safe_load(f) or {}
        except (OSError, yaml.YAMLError) as e:
            raise ReplayError('%s: %s' % (config_path, e))
        section = doc.get('pf_localizer') if isinstance(doc, dict) else None
        if not isinstance(section, dict):
            raise ReplayError('%s has no pf_localizer section: only the filter is replayed' % config_path)
        items += ['%s=%s' % (k, json.dumps(v)) for k, v in section.items()]
    for item in sets:
        name, sep, _ = item.partition('=')
        if not sep or not name:
            raise ReplayError('--set takes NAME=VALUE, not %r' % item)
        items.append(item)
    return items


def sweep_worlds(sweep_dir, only=()):
    """The finished worlds of a sweep folder (results/bench/worlds/<seed>): their result dicts."""
    paths = sorted(glob.glob(os.path.join(sweep_dir, 'world_*.json')))
    if not paths:
        raise ReplayError('%s holds no world_*.json: not a finished sweep (make bench BENCH=worlds)' % sweep_dir)
    worlds = []
    for path in paths:
        with open(path, encoding='utf-8') as f:
            world = json.load(f)
        if not only or world['name'] in only:
            worlds.append(world)
    missing = set(only) - {w['name'] for w in worlds}
    if missing:
        raise ReplayError('%s has no result for %s' % (sweep_dir, ', '.join(sorted(missing))))
    return worlds


def replay_cmd(inputs, dataset, out, init, sets):
    cmd = ['/usr/bin/python3', PF_REPLAY, '--inputs', inputs, '--dataset', dataset, '--out', out, '--init', init]
    for item in sets:
        cmd += ['--set', item]
    return cmd


def replay_world(world, sweep_dir, out_dir, sets, run=subprocess.run, inits=('known', 'global')):
    """Replays one world's runs (those of `inits`); returns its entry: the replayed W and
    integrity per init, the sweep's own beside them, and the problems met."""
    from satloc.tum import TumError, read_tum
    entry = {'name': world['name'], 'params': world.get('params'), 'vo_t_err_pct': world.get('vo_t_err_pct'),
             'sweep': {'known': world.get('known'), 'global': world.get('global'),
                       'integrity': world.get('integrity') or {}},
             'known': judge.failed_run(), 'global': None, 'integrity': {}, 'problems': [], 'error': world.get('error')}
    if entry['error']:
        return entry
    try:
        gt = read_tum(os.path.join(world['dataset'], 'ground_truth.tum'))
    except (OSError, TumError) as e:
        entry['error'] = 'the dataset has no readable ground truth: %s' % e
        return entry
    for init in inits:
        if init == 'global' and world.get('global') is None:
            continue
        entry[init] = judge.failed_run()
        inputs = os.path.join(sweep_dir, 'runs', world['name'], init, 'pf_inputs.bag')
        if not os.path.isfile(inputs):
            entry['problems'].append('%s: missing (a sweep before localize --record-pf-inputs)' % inputs)
            continue
        out = os.path.join(out_dir, 'runs', world['name'], init)
        os.makedirs(out, exist_ok=True)
        with open(os.path.join(out, 'replay.log'), 'w', encoding='utf-8') as log:
            status = run(replay_cmd(inputs, world['dataset'], out, init, sets), stdout=log,
                         stderr=subprocess.STDOUT).returncode
        if status != 0:
            entry['problems'].append('pf_replay of %s --init %s failed (exit %d): see %s'
                                     % (world['name'], init, status, os.path.join(out, 'replay.log')))
            continue
        try:
            entry[init] = judge.run_figures(gt, read_tum(os.path.join(out, 'trajectory_pf_online.tum')), init)
        except (OSError, TumError, ValueError) as e:
            entry['problems'].append(str(e))
        try:
            with open(os.path.join(out, 'metrics.json'), encoding='utf-8') as f:
                entry['integrity'][init] = judge.integrity_of(json.load(f))
        except (OSError, ValueError) as e:
            entry['problems'].append('%s: %s' % (out, e))
    return entry


def compare(entries, baseline, ranges):
    """The summaries of the replayed worlds, of the baseline replayed (None without overrides)
    and of the sweep's own, side by side."""
    own = [dict(e, known=e['sweep']['known'] or judge.failed_run(), integrity=e['sweep']['integrity'],
                **{'global': e['sweep']['global']}) for e in entries]
    return {'replayed': judge.summary(entries, ranges),
            'baseline': judge.summary(baseline, ranges) if baseline is not None else None,
            'sweep': judge.summary(own, ranges)}


def replay_all(worlds, sweep_dir, out_dir, sets, jobs, inits):
    os.makedirs(out_dir, exist_ok=True)
    with ThreadPoolExecutor(max(1, jobs)) as pool:
        return list(pool.map(lambda w: replay_world(w, sweep_dir, out_dir, sets, inits=inits), worlds))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--sweep', required=True, help='a sweep folder: results/bench/worlds/<seed>')
    ap.add_argument('--out', required=True, help='where replay.json and runs/ go')
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE', help='a pf_localizer parameter')
    ap.add_argument('--config', default=None, help="a localize --config YAML: its pf_localizer section")
    ap.add_argument('--jobs', type=int, default=2, help='replays at once (default 2)')
    ap.add_argument('--only', nargs='+', default=(), metavar='NAME', help='these worlds only')
    ap.add_argument('--baseline', choices=('auto', 'yes', 'no'), default='auto',
                    help='replay the baseline too: auto = when the sweep was made by another commit')
    ap.add_argument('--init', choices=('known', 'global', 'both'), default='both',
                    help='which runs to replay (a global one keeps 50,000 particles until it converges: the dearest)')
    args = ap.parse_args(argv)
    from satloc.worlds.sweep import param_ranges
    try:
        sets = overrides(args.config, args.set)
        worlds = sweep_worlds(args.sweep, args.only)
    except ReplayError as e:
        print('satloc.worlds.replay: %s' % e, file=sys.stderr)
        return 2
    inits = ('known', 'global') if args.init == 'both' else (args.init,)
    entries = replay_all(worlds, args.sweep, args.out, sets, args.jobs, inits)
    from satloc.worlds.sweep import code_version
    other_code = any(w.get('code') != code_version() for w in worlds)
    with_baseline = args.baseline == 'yes' or (args.baseline == 'auto' and bool(sets) and other_code)
    baseline = (replay_all(worlds, args.sweep, os.path.join(args.out, 'baseline'), [], args.jobs, inits)
                if with_baseline else None)
    small = any(w.get('small') for w in worlds)
    doc = {'sweep': os.path.abspath(args.sweep), 'overrides': sets, 'worlds': entries, 'baseline': baseline,
           'summary': compare(entries, baseline, param_ranges(small))}
    from satloc.tum import atomic_write_text
    atomic_write_text(os.path.join(args.out, 'replay.json'), json.dumps(doc, indent=1) + '\n')
    for name in ('sweep', 'baseline', 'replayed'):
        s = doc['summary'][name]
        if s is None:
            continue
        print('%-8s known_success %s %%, global_success %s %%, max p50 %s m, integrity %s'
              % (name, _fmt(s['known_success_pct']), _fmt(s['global_success_pct']), _fmt(s['max_p50_m']),
                 json.dumps(s['integrity'])))
    problems = [p for e in entries + (baseline or []) for p in e['problems']]
    for p in problems:
        print('satloc.worlds.replay: %s' % p, file=sys.stderr)
    return 1 if problems else 0


def _fmt(value):
    return 'n/a' if value is None else '%.1f' % value


if __name__ == '__main__':
    sys.exit(main())
