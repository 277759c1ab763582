#!/usr/bin/env python3
"""pf_replay.py: the particle filter alone on the inputs recorded from a localize run.

    bench/pf_replay.py --inputs PF_INPUTS.bag --dataset DATASET --out OUT [--init known|global]
                       [--set name=value ...] [--diagnose]

PF_INPUTS.bag holds vo/odometry, topview/features and the map layers of one run (record them
with `rosbag record` beside `localize`). The filter takes config/pf_localizer.yaml with the
--set overrides, exactly as the node reads them; --init known starts it at the ground truth of
the first VO frame (the node's init_sigma_xy / init_sigma_yaw). It starts its own ROS master
for the parameters, writes OUT/trajectory_pf_{online,smoothed}.tum and OUT/replay.json, runs
evaluate and prints the pf_online and pf_smoothed figures. --diagnose writes OUT/diagnose.csv: the
likelihood factors at the dataset's ground truth against the particles' (bench/pf_diagnose.h;
--set diagnose_every=N, --set compare_tum=TUM for the factors along another trajectory too).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'src'))


def first_stamp(bag_path):
    import rosbag
    with rosbag.Bag(bag_path) as bag:
        for topic, msg, _ in bag.read_messages():
            # /vo/odometry; /satloc/vo/odometry; vo/odometry from localize --record-pf-inputs
            if ('/' + topic).endswith('/vo/odometry'):
                return msg.header.stamp.to_sec()
    raise SystemExit('pf_replay: %s has no /vo/odometry' % bag_path)


def ground_truth_pose(dataset, stamp):
    from satloc.tum import read_tum, quaternion_to_matrix
    gt = read_tum(os.path.join(dataset, 'ground_truth.tum'))
    i = min(range(len(gt.stamps)), key=lambda k: abs(gt.stamps[k] - stamp))
    r = quaternion_to_matrix(gt.quaternions[i])[0]
    return [float(gt.positions[i, 0]), float(gt.positions[i, 1]), math.atan2(r[1, 0], r[0, 0])]


def parse_value(text):
    import yaml
    return yaml.safe_load(text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--inputs', required=True)
    ap.add_argument('--dataset', required=True)
    ap.add_argument('--out', required=True)
    ap.add_argument('--init', choices=['known', 'global'], default='known')
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE')
    ap.add_argument('--diagnose', action='store_true', help='write OUT/diagnose.csv against the ground truth')
    args = ap.parse_args(argv)
    import yaml
    with open(os.path.join(HERE, '..', 'config', 'pf_localizer.yaml'), encoding='utf-8') as f:
        params = yaml.safe_load(f)
    for item in args.set:
        name, sep, value = item.partition('=')
        if not sep or not name:
            ap.error('--set takes NAME=VALUE, not %r' % item)
        params[name] = parse_value(value)
    params.update(init_mode=args.init, bag=os.path.abspath(args.inputs), out=os.path.abspath(args.out))
    if args.diagnose:
        params['truth_tum'] = os.path.abspath(os.path.join(args.dataset, 'ground_truth.tum'))
    if args.init == 'known':
        params['init_pose'] = ground_truth_pose(args.dataset, first_stamp(args.inputs))
    os.makedirs(args.out, exist_ok=True)
    from satloc.localize import free_port
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI='http://127.0.0.1:%d' % port)
    master = subprocess.Popen(['rosmaster', '--core', '-p', str(port)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, env=env)
    try:
        import rosgraph
        for _ in range(100):
            if rosgraph.is_master_online('http://127.0.0.1:%d' % port):
                break
            time.sleep(0.1)
        import xmlrpc.client
        proxy = xmlrpc.client.ServerProxy('http://127.0.0.1:%d' % port)
        for name, value in params.items():
            proxy.setParam('/pf_replay', '/pf_replay/' + name, value)
        r = subprocess.run(['rosrun', 'satloc', 'satloc_pf_replay', '__name:=pf_replay'], env=env)
        if r.returncode:
            return r.returncode
    finally:
        master.terminate()
        master.wait()
    with open(os.path.join(args.out, 'run.json'), 'w', encoding='utf-8') as f:
        json.dump({'init': args.init}, f)
    r = subprocess.run(['rosrun', 'satloc', 'evaluate', '--dataset', args.dataset, '--results', args.out,
                        '--init', args.init, '--no-plots'], capture_output=True, text=True)
    if r.returncode:
        print(r.stderr or r.stdout, file=sys.stderr)
        return r.returncode
    with open(os.path.join(args.out, 'metrics.json'), encoding='utf-8') as f:
        metrics = json.load(f)
    for name in ('pf_online', 'pf_smoothed'):
        m = metrics.get(name, {})
        print('%-12s %s' % (name, ' '.join('%s %.2f' % (k, v) for k, v in sorted(m.items())
                                           if isinstance(v, (int, float)))))
    return 0


if __name__ == '__main__':
    sys.exit(main())
