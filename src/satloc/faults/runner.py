"""Runs the fault suite: each case in its own localize run (its own master and nodes, in a
child process, since rospy initializes once per process), then judges the outcome.

    python3 -m satloc.faults.runner --out DIR [--quick] [--only NAME ...] [--data DIR]

writes DIR/<case>/ (the run's files, nodes.log, fault.json) and DIR/faults.json, and prints a
table; it exits 1 when any case fails. `make faults` runs all of them, `make test` the quick ones.
"""
import argparse
import json
import os
import re
import signal
import subprocess
import sys
import time
import types

import numpy as np

from satloc.faults import catalog
from satloc.tum import atomic_write_text

# The lines of nodes.log that nodes and roslaunch say: "[ WARN] [t]: text", "[node-N] process ..."
SAID = re.compile(r'^\s*(\[\s*(DEBUG|INFO|WARN|ERROR|FATAL)\s*\]|\[[\w/]+-\d+\] )')
ANSI = re.compile(r'\x1b\[[0-9;]*m|\x1b\]2;[^\x07]*\x07')
DIED = re.compile(r'\[([\w/]+)-\d+\] process has died \[pid \d+, exit code (-?\d+)')
RUN_TIMEOUT_S = 600.0
REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.realpath(__file__)), '..', '..', '..'))


def _key(stamp_s):
    return int(round(stamp_s * 1e6))


def measure(playback, fault, truth, end_index, recover_frames):
    """The outcome of the estimates: (errors after recovery, answered share after recovery,
    final error), from pf/pose against the ground truth of each frame's original stamp."""
    from satloc.evaluation import associate
    box = playback.inbox['pf']
    after = playback.stamps[end_index + recover_frames:]
    if not after:
        return [], 0.0, None
    answered = [s for s in after if box.has(s)]
    stamps = np.array([fault.truth_stamp.get(_key(s.to_sec()), s.to_sec()) for s in answered])
    if not len(stamps):
        return [], 0.0, None
    gi, ei = associate(truth.stamps, stamps)
    xy = np.array([[box.get(s).pose.pose.position.x, box.get(s).pose.pose.position.y] for s in answered])
    errors = np.hypot(*(xy[ei] - truth.positions[gi, :2]).T)
    return errors.tolist(), len(answered) / len(after), float(errors[-1]) if len(errors) else None


class _Counted:
    """The bag's frames, counted, so that the end of a fault's window is known in published frames."""

    def __init__(self, frames, fault, playback):
        self.frames, self.fault, self.playback, self.n = frames, fault, playback, 0

    def __iter__(self):
        for item in self.frames:
            if self.n == self.fault.last and self.fault.end_index is None:
                self.fault.end_index = len(self.playback.stamps)
            self.n += 1
            yield item


def _stop_child(signum, frame):
    """SIGINT / SIGTERM in a child: the run stops at its next wait and brings its nodes down."""
    from satloc import playback
    playback.stop_requested.set()


def run_one(case, data, out):
    """Child: one localize run with the case's injector; writes out/fault.json."""
    import rospy  # noqa: F401 (fails here, clearly, without ROS)
    from satloc import localize
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stop_child)
    from satloc.tum import read_tum
    fault = case.make()
    fault.end_index = getattr(fault, 'end_index', None)
    inner = fault.stream
    fault.stream = lambda frames, playback: inner(iter(_Counted(frames, fault, playback)), playback)
    dataset = os.path.join(data, case.dataset)
    if hasattr(fault, 'prepare_dataset'):  # a drive made from the case's (kidnapped)
        dataset = fault.prepare_dataset(dataset)
    args = types.SimpleNamespace(dataset=dataset, out=out, init='known', rate=case.rate, window=1, quiet=True,
                                 rviz=False, nodelets=case.nodelets, respawn=case.respawn, config=None,
                                 map_timeout_s=case.map_timeout_s, map=None, use_sim_time=case.use_sim_time)
    if hasattr(fault, 'prepare'):  # a broken or cropped map bundle
        args.map = fault.prepare(dataset, out)
    if isinstance(case.config, str):
        args.config = os.path.join(REPO, case.config)
    elif case.config:
        args.config = os.path.join(out, 'overrides.yaml')
        os.makedirs(out, exist_ok=True)
        atomic_write_text(args.config, json.dumps(case.config))
    evaluate = ['rosrun', 'satloc', 'evaluate']
    report = {'case': case.name, 'error': None}
    os.makedirs(out, exist_ok=True)
    try:
        localize.run(args, evaluate, fault=fault)
    except (localize.LocalizeError, localize.Interrupted) as e:
        report['error'] = str(e)
    pb = fault.playback
    if pb is not None and pb.stamps:
        truth = read_tum(os.path.join(dataset, 'ground_truth.tum'))
        end = fault.end_index if fault.end_index is not None else len(pb.stamps)
        errors, share, final = measure(pb, fault, truth, end, int(round(case.recover_s * 10)))
        report.update(frames=len(pb.stamps), fault_end_frame=end, answered_after=share, final_error_m=final,
                      max_error_after_m=max(errors) if errors else None, events=fault.events)
    if hasattr(fault, 'evaluate'):  # the injector's own figure (the kidnapping's recovery time)
        report.update(fault.evaluate(dataset, out))
    report['files'] = check_files(out)
    atomic_write_text(os.path.join(out, 'fault.json'), json.dumps(report, indent=1))


def check_files(out):
    """Whether each result file that the run wrote is whole: JSON parses, TUM files parse."""
    from satloc.tum import read_tum
    status = {}
    for name in sorted(os.listdir(out)):
        path = os.path.join(out, name)
        try:
            if name.endswith('.json') and name != 'fault.json':
                with open(path, encoding='utf-8') as f:
                    json.load(f)
            elif name.endswith('.tum') and os.path.getsize(path) > 0:
                read_tum(path)
            else:
                continue
            status[name] = 'ok'
        except (ValueError, OSError) as e:
            status[name] = 'corrupt: %s' % e
    return status


def said(log_text):
    """The nodes' and roslaunch's own lines of a nodes.log, without colours."""
    lines = (ANSI.sub('', line) for line in log_text.splitlines())
    return '\n'.join(line for line in lines if SAID.match(line))


def died(log_text):
    """(node, exit code) of every process that roslaunch saw die."""
    return [(m.group(1).split('/')[-1], int(m.group(2))) for m in DIED.finditer(log_text)]


def judge(case, report, log_text):
    """The list of the ways the case failed (empty: it passed)."""
    failures = []
    if case.expect_error:
        if not report.get('error') or not re.search(case.expect_error, report['error']):
            failures.append('expected an error matching %r, got %r' % (case.expect_error, report.get('error')))
    elif report.get('error'):
        failures.append('the run failed: %s' % report['error'])
    if case.message and not re.search(case.message, log_text + '\n' + (report.get('error') or ''), re.I):
        failures.append('no message matching %r in nodes.log' % case.message)
    crashed = [(n, c) for n, c in died(log_text) if (n, c) != (case.kills, case.exit_code)]
    if crashed:
        failures.append('crashed: %s' % ', '.join('%s (exit %d)' % nc for nc in crashed))
    if not case.expect_error:
        share, final = report.get('answered_after', 0.0), report.get('final_error_m')
        worst = report.get('max_error_after_m')
        if share < catalog.ANSWERED_SHARE:
            failures.append('pf/pose answered %.0f %% of the frames after recovery (< %.0f %%)'
                            % (100 * share, 100 * catalog.ANSWERED_SHARE))
        if final is None or final > case.error_m:
            failures.append('final error %s m (bound %.1f)' % (final, case.error_m))
        if worst is not None and worst > case.error_m:
            failures.append('error after recovery up to %.2f m (bound %.1f)' % (worst, case.error_m))
    if 'recovered_after_s' in report and (report['recovered_after_s'] is None
                                          or report['recovered_after_s'] > case.recover_s):
        failures.append('not back under 5 m for good within %.0f s (%s)' % (case.recover_s, report['recovered_after_s']))
    corrupt = {k: v for k, v in report.get('files', {}).items() if v != 'ok'}
    if corrupt:
        failures.append('corrupt files: %s' % corrupt)
    return failures


def first_message(case, log_text, error, folder=''):
    """The first line that matched the case's message, for the table: without its level and
    time, the run's folder, or roslaunch's command line."""
    for line in (log_text + '\n' + (error or '')).splitlines():
        if case.message and re.search(case.message, line, re.I):
            line = re.sub(r'^\[[^\]]*\] \[[0-9., ]*\]: ', '', line).replace(folder.rstrip('/') + '/', '')
            return line.split(', cmd ')[0].strip()[:200]
    return ''


def run_all(cases, data, out, python=sys.executable):
    os.makedirs(out, exist_ok=True)
    results = []
    for case in cases:
        folder = os.path.join(out, case.name)
        t0 = time.time()
        env = dict(os.environ, PYTHONHASHSEED='0')
        child = subprocess.Popen([python, '-m', 'satloc.faults.runner', '--one', case.name, '--data', data,
                                  '--out', folder], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            _, stderr = child.communicate(timeout=RUN_TIMEOUT_S)
            child_error = stderr.strip()[-2000:] if child.returncode else None
        except subprocess.TimeoutExpired:
            child.terminate()  # it brings its nodes down
            child.communicate(timeout=60)
            child_error = 'the run did not end within %.0f s' % RUN_TIMEOUT_S
        except BaseException:  # Ctrl-C, SIGTERM: the child ends its run (and its nodes) first
            child.terminate()
            child.communicate(timeout=60)
            raise
        report = {}
        try:
            with open(os.path.join(folder, 'fault.json'), encoding='utf-8') as f:
                report = json.load(f)
        except (OSError, ValueError) as e:
            report = {'error': child_error or 'no fault.json: %s' % e}
        log_path = os.path.join(folder, 'nodes.log')
        log_text = said(open(log_path, encoding='utf-8', errors='replace').read()) if os.path.exists(log_path) else ''
        failures = judge(case, report, log_text) if not child_error else ['the runner failed: %s' % child_error]
        results.append(dict(report, case=case.name, group=case.group, what=case.what,
                            seconds=round(time.time() - t0, 1), passed=not failures, failures=failures,
                            message=first_message(case, log_text, report.get('error'), folder)))
        print('%-22s %s %5.0f s  %s' % (case.name, 'ok  ' if not failures else 'FAIL', time.time() - t0,
                                       '; '.join(failures) or results[-1]['message'][:110]), flush=True)
    atomic_write_text(os.path.join(out, 'faults.json'), json.dumps(results, indent=1))
    atomic_write_text(os.path.join(out, 'faults.md'), table(results))
    return results


def _m(value):
    return '-' if value is None else '%.2f' % value


def table(results):
    """The outcome of every case as a Markdown table (TESTING.md holds one)."""
    rows = ['| fault | injected | outcome | message (first line that names the cause) | final error m | '
            'max error after recovery m | pf/pose after recovery |', '|---|---|---|---|---|---|---|']
    for r in results:
        outcome = 'ok' if r['passed'] else 'FAILED: ' + '; '.join(r['failures'])
        share = r.get('answered_after')
        if r.get('rerun'):
            outcome += ' (re-run)'
        if r.get('recovered_after_s') is not None:
            outcome += ', back under 5 m for good %.1f s after the jump' % r['recovered_after_s']
        rows.append('| %s | %s | %s | %s | %s | %s | %s |' % (
            r['case'], r['what'], outcome, r['message'].replace('|', '/')[:160] or '-', _m(r.get('final_error_m')),
            _m(r.get('max_error_after_m')), '-' if share is None else '%.0f %%' % (100 * share)))
    return '\n'.join(rows) + '\n'


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--out', help='results folder (required to run)')
    p.add_argument('--data', default='data', help='folder of the drives (ci_small/, demo/)')
    p.add_argument('--quick', action='store_true', help="only the quick cases (make test's subset)")
    p.add_argument('--only', nargs='+', default=None, metavar='NAME', help='these cases')
    p.add_argument('--one', default=None, help=argparse.SUPPRESS)  # child mode
    p.add_argument('--list', action='store_true', help='list the cases and exit')
    p.add_argument('--datasets', action='store_true', help='print the drives that the cases need and exit')
    a = p.parse_args(argv)
    if a.one and a.out:
        run_one(catalog.by_name([a.one])[0], a.data, a.out)
        return 0
    try:
        cases = catalog.by_name(a.only) if a.only else [c for c in catalog.CASES if c.quick or not a.quick]
    except KeyError as e:
        p.error(str(e))
    if a.datasets:
        print(' '.join(sorted({c.dataset for c in cases})))
        return 0
    if a.list:
        for c in cases:
            print('%-22s %-10s %s' % (c.name, c.group, c.what))
        return 0
    if not a.out:
        p.error('--out is required to run the cases')
    signal.signal(signal.SIGTERM, _raise_interrupt)  # like Ctrl-C: the running case is stopped cleanly
    try:
        results = run_all(cases, a.data, a.out)
    except KeyboardInterrupt:
        print('faults: interrupted', file=sys.stderr)
        return 130
    failed = [r['case'] for r in results if not r['passed']]
    print('faults: %d of %d passed%s' % (len(results) - len(failed), len(results),
                                          '; FAILED: ' + ', '.join(failed) if failed else ''))
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
