#!/usr/bin/env python3
"""pf_blackouts.py: how the particle filter comes back after blackouts of all vision.

    bench/pf_blackouts.py --inputs PF_INPUTS.bag --dataset DATASET --out OUT
                          [--starts 6 15 25 ...] [--length 4.6] [--set name=value ...]

For each start (s after the first VO frame) it cuts `length` seconds of vo/odometry and
topview/features out of a recording of the filter's inputs (as the fault suite's
kill_nodelet_manager does to a live chain: 4.6 s without any vision), replays the rest with
bench/pf_replay.py --init known (the node's rule: the step over the gap is unobserved), and
measures the online error against the dataset's ground truth: its maximum from 5 s to 40 s
after the blackout, the fault suite's window, and at the end. A blackout passes when that
maximum is under --bound (3 m, the suite's). Prints one row per blackout and the count of
passes; OUT/blackouts.json holds the rows.
"""
import argparse
import bisect
import json
import math
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'src'))

VISION = ('/vo/odometry', '/topview/features')


def cut_blackout(src, dst, start_s, length_s):
    """Copies the bag without the vision messages stamped in [t0 + start, t0 + start + length)."""
    import rosbag
    t0 = None
    with rosbag.Bag(src) as bag_in, rosbag.Bag(dst, 'w') as bag_out:
        for topic, msg, t in bag_in.read_messages():
            if topic.endswith(VISION):
                stamp = msg.header.stamp.to_sec()
                t0 = stamp if t0 is None else t0
                if start_s <= stamp - t0 < start_s + length_s:
                    continue
            bag_out.write(topic, msg, t)


def errors(dataset, online_tum):
    """(stamps, planar errors) of the online trajectory against the ground truth."""
    from satloc.tum import read_tum
    gt = read_tum(os.path.join(dataset, 'ground_truth.tum'))
    est = read_tum(online_tum)
    gts = list(gt.stamps)
    rows = []
    for t, p in zip(est.stamps, est.positions):
        i = min(bisect.bisect_left(gts, t), len(gts) - 1)
        rows.append((t - gts[0], math.hypot(p[0] - gt.positions[i][0], p[1] - gt.positions[i][1])))
    return rows


def judge(rows, start_s, length_s, bound):
    end = start_s + length_s
    window = [e for t, e in rows if end + 5.0 <= t < end + 40.0]
    return {'start_s': start_s, 'max_after_m': max(window) if window else None,
            'final_m': rows[-1][1] if rows else None,
            'passed': bool(window) and max(window) < bound}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--inputs', required=True)
    ap.add_argument('--dataset', required=True)
    ap.add_argument('--out', required=True)
    ap.add_argument('--starts', type=float, nargs='+', default=[6, 15, 25, 40, 55, 70, 90])
    ap.add_argument('--length', type=float, default=4.6)
    ap.add_argument('--bound', type=float, default=3.0)
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE')
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    results = []
    for start in args.starts:
        name = 'blackout_%g' % start
        bag = os.path.join(args.out, name + '.bag')
        cut_blackout(args.inputs, bag, start, args.length)
        run = os.path.join(args.out, name)
        cmd = [sys.executable, os.path.join(HERE, 'pf_replay.py'), '--inputs', bag, '--dataset', args.dataset,
               '--out', run, '--init', 'known'] + sum((['--set', s] for s in args.set), [])
        with open(run + '.log', 'w') as log:
            r = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT)
        os.remove(bag)
        if r.returncode != 0:
            raise SystemExit('pf_blackouts: pf_replay failed for the blackout at %g s (see %s.log)' % (start, run))
        row = judge(errors(args.dataset, os.path.join(run, 'trajectory_pf_online.tum')), start, args.length,
                    args.bound)
        results.append(row)
        print('blackout at %5.1f s: max %6.2f m from 5 to 40 s after, final %6.2f m  %s' % (
            start, row['max_after_m'] if row['max_after_m'] is not None else float('nan'),
            row['final_m'], 'passed' if row['passed'] else 'FAILED'), flush=True)
    passed = sum(r['passed'] for r in results)
    print('blackouts: %d of %d passed' % (passed, len(results)))
    with open(os.path.join(args.out, 'blackouts.json'), 'w', encoding='utf-8') as f:
        json.dump({'length_s': args.length, 'bound_m': args.bound, 'set': args.set, 'blackouts': results}, f, indent=1)


if __name__ == '__main__':
    main()
