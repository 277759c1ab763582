"""The world sweep (make bench BENCH=worlds, DESIGN §9 worlds.json, issue 12).

  python3 -m satloc.worlds.sweep --seed S --count N [--small] [--workers K | --scheduler tcp://H:P]

draws N worlds (satloc.worlds.draw) into DATA/<tag>/worlds/, and runs each world that is not
done yet as one Dask task (satloc.worlds.runner.run_world: simulate, localize --init known,
and --init global on every third world), on a LocalCluster of K worker processes of one
thread each, or on a user's scheduler. A world is done when its result JSON
RESULTS/worlds/<tag>/<name>.json exists and was made from the same world YAML (its SHA-256) by
the same commit, so an interrupted sweep keeps the worlds it finished and a re-run skips them,
while a sweep after a change of the code runs them all again.
worlds.json is then assembled from the result files alone; worlds.png plots it.
<tag> is the seed, "<seed>-small" with --small.

A user's cluster must run its workers with build/env.sh sourced and see this repository and
the data and results folders at the same paths (a shared file system).
"""
import argparse
import hashlib
import json
import os
import signal
import sys
import time

from satloc.worlds import draw, judge, runner


def param_ranges(small):
    ranges = dict(draw.RANGES)
    if small:
        ranges['route.length_m'] = draw.SMALL_LENGTH_M
    return ranges


def code_version():
    """The repository's commit (None outside a git checkout): results of other code are not reused."""
    import subprocess
    try:
        r = subprocess.run(['git', '-C', runner.repo_root(), 'rev-parse', 'HEAD'], capture_output=True, text=True,
                           timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def plan(seed, count, small, data_root, results_root, shared=None, keep_bags=False, config=None):
    """Draws the worlds and returns their jobs (runner.make_job), in index order. config: a
    localize --config OVERRIDES.yaml for every run (its sha256 is part of the runs' stamp, not
    of the datasets': the same drives serve every config)."""
    tag = '%d%s' % (seed, '-small' if small else '')
    code = code_version()
    extra = {}
    if config:
        with open(config, 'rb') as f:
            extra = {'config': os.path.abspath(config), 'config_sha256': hashlib.sha256(f.read()).hexdigest()}
    paths = draw.draw_worlds(count, seed, os.path.join(data_root, tag, 'worlds'), small, shared)
    jobs = []
    for index, path in enumerate(paths):
        with open(path, 'rb') as f:
            sha = hashlib.sha256(f.read()).hexdigest()
        jobs.append(runner.make_job(index, seed, small, path, os.path.join(data_root, tag),
                                    os.path.join(results_root, 'worlds', tag), draw.params_of(seed, index, small),
                                    world_sha256=sha, code=code, keep_bags=keep_bags, **extra))
    return jobs


def read_result(job):
    """The world's result if it is done (made from the same world YAML by the same commit), else None."""
    try:
        with open(job['result'], encoding='utf-8') as f:
            result = json.load(f)
    except (OSError, ValueError):
        return None
    same = (result.get('world_sha256') == job['world_sha256'] and result.get('code') == job.get('code')
            and result.get('config_sha256') == job.get('config_sha256'))
    return result if same else None


def _client(scheduler, workers):
    from distributed import Client, LocalCluster
    if scheduler:
        return Client(scheduler), None
    # memory_limit 0: the memory is the subprocesses', which the nanny would not see anyway.
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, memory_limit=0,
                           dashboard_address=None)
    return Client(cluster), cluster


def run_pending(jobs, scheduler=None, workers=1, run_cmd=runner.run_command, log=print):
    """Runs the jobs that are not done through Dask; returns {name: error text} of the tasks
    that raised (they stay not done)."""
    todo = [j for j in jobs if read_result(j) is None]
    for j in jobs:
        if j not in todo:
            log('worlds: %s is done (%s): skipped' % (j['name'], j['result']))
    if not todo:
        return {}
    from distributed import as_completed
    client, cluster = _client(scheduler, workers)
    failed = {}
    try:
        futures = {client.submit(runner.run_world, j, run_cmd=run_cmd,
                                 key='satloc-world-%s-%s' % (j['world_sha256'][:12], j['name']), pure=False,
                                 priority=-j['index']): j for j in todo}
        for future in as_completed(futures):
            job = futures[future]
            try:
                r = future.result()
            except Exception as e:  # noqa: B902 (a task's error: the others go on)
                failed[job['name']] = '%s: %s' % (type(e).__name__, e)
                log('worlds: %s FAILED: %s' % (job['name'], failed[job['name']]))
                continue
            log('worlds: %s done in %.0f s (%s)' % (job['name'], r['timing_s'].get('total', 0.0), ', '.join(
                '%s %.0f s' % (k, v) for k, v in r['timing_s'].items() if k != 'total')))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return failed


def _world_entry(result):
    entry = {k: result[k] for k in ('name', 'params', 'frames', 'distance_m', 'max_yaw_rate_deg_s',
                                    'max_lateral_acc_mps2', 'vo_t_err_pct')}
    for init in ('known', 'global'):
        w = result.get(init)
        entry[init] = None if w is None else {k: w.get(k) for k in judge.W_KEYS}
    entry['integrity'] = result.get('integrity') or {}  # issue 13's figures of each run (not in DESIGN §9's W)
    return entry


def assemble(seed, jobs, small=False):
    """worlds.json (DESIGN §9's keys, and the summary's max_p50_m) from the done worlds' result
    files, and the names of the worlds not done."""
    results = [read_result(j) for j in jobs]
    done = [r for r in results if r is not None]
    missing = [j['name'] for j, r in zip(jobs, results) if r is None]
    summary = judge.summary(done, param_ranges(small))
    return {'seed': seed, 'count': len(jobs), 'worlds': [_world_entry(r) for r in done],
            'summary': summary}, missing


def _write(doc, results):
    """worlds.json and worlds.png into `results`, and the summary on stdout."""
    from satloc.tum import atomic_write_text
    from satloc.worlds.plot import plot_worlds
    os.makedirs(results, exist_ok=True)
    atomic_write_text(os.path.join(results, 'worlds.json'), json.dumps(doc, indent=1) + '\n')
    plot_worlds(doc, os.path.join(results, 'worlds.png'))
    print(json.dumps(doc['summary'], indent=1))


def main(argv=None):
    p = argparse.ArgumentParser(prog='worlds sweep', description=__doc__.split('\n\n')[0])
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--count', type=int, default=16)
    p.add_argument('--small', action='store_true', help='the --small worlds (short routes, 320 px cameras)')
    p.add_argument('--workers', type=int, default=1, help='LocalCluster worker processes (one thread each)')
    p.add_argument('--scheduler', default=None, help='a running Dask scheduler, tcp://host:port')
    p.add_argument('--data', default='data/worlds', help='folder of the drawn worlds and their datasets')
    p.add_argument('--results', default='results/bench', help='folder of worlds.json, worlds.png, worlds/')
    p.add_argument('--config', default=None, help='localize --config OVERRIDES.yaml for every run (to judge a '
                   'change of defaults on the sweep; keep its results apart with --results)')
    p.add_argument('--keep-bags', action='store_true', help='keep each world\'s drive.bag and gt_disparity/ '
                   '(by default removed once the world is judged: tens of GB for a long full-size drive)')
    args = p.parse_args(argv)
    if args.count < 1 or args.workers < 1:
        p.error('--count and --workers must be at least 1')
    start = time.time()
    # SIGTERM as Ctrl-C: the cluster is closed, its workers' commands stop (runner.run_command).
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        jobs = plan(args.seed, args.count, args.small, args.data, args.results, keep_bags=args.keep_bags,
                    config=args.config)
    except (draw.DrawError, OSError) as e:
        print('worlds sweep: error: %s' % e, file=sys.stderr)
        return 2
    try:
        failed = run_pending(jobs, args.scheduler, args.workers)
    except KeyboardInterrupt:
        # worlds.json of the worlds done so far ('count' says how many were asked for), so that
        # a long sweep stopped early still has its summary; a second Ctrl-C skips it.
        done, summary = 0, ''
        try:
            doc, _ = assemble(args.seed, jobs, args.small)
            done = len(doc['worlds'])
            if done:
                _write(doc, args.results)
                summary = ', their summary in %s' % os.path.join(args.results, 'worlds.json')
        except KeyboardInterrupt:
            done = sum(read_result(j) is not None for j in jobs)
        print('worlds sweep: interrupted with %d of %d worlds done (kept in %s%s); run it again to go on'
              % (done, len(jobs), os.path.dirname(jobs[0]['result']), summary), file=sys.stderr)
        return 130
    doc, missing = assemble(args.seed, jobs, args.small)
    _write(doc, args.results)
    print('worlds sweep: %d of %d worlds done, %.0f s' % (len(doc['worlds']), len(jobs), time.time() - start))
    if missing:
        print('worlds sweep: not done: %s %s' % (', '.join(missing), json.dumps(failed)), file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
