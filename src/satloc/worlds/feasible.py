"""Is every drawn drive one a car can make? (issue 24's feasibility figure)

  python3 -m satloc.worlds.feasible --count 64 --seed 1 [--small] [--json OUT.json]

Draws the worlds as `worlds draw` does and builds each one's drive with the simulator's World,
without rendering: its poses are the ground truth that `simulate` writes to ground_truth.tum,
so satloc.sim.feasibility measures here what it measures on a dataset. Prints one line per
world and a summary; exits 1 when a drive breaks a limit of its world's `vehicle.*` keys (or a
world cannot be built), 0 otherwise.
"""
import argparse
import json
import math
import os
import sys
import tempfile

import numpy as np


def world_stats(path):
    """drive_stats of the ground truth of the world file `path`."""
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    from satloc.sim.feasibility import drive_stats
    world = load_world(path=path)
    w = World(world)
    poses = np.array(w.poses)
    yaw = np.arctan2(poses[:, 1, 0], poses[:, 0, 0])
    return drive_stats(w.times, poses[:, :3, 3], yaw), world['vehicle']


def violations(stats, vehicle):
    """The limits of `vehicle` that the drive's `stats` break (names), none when feasible."""
    out = []
    if stats['max_yaw_rate_deg_s'] > vehicle['max_yaw_rate_deg_s']:
        out.append('yaw rate %.1f deg/s' % stats['max_yaw_rate_deg_s'])
    if stats['max_lateral_acc_mps2'] > vehicle['max_lateral_acc_mps2']:
        out.append('lateral acceleration %.2f m/s^2' % stats['max_lateral_acc_mps2'])
    if stats['max_accel_mps2'] > vehicle['max_accel_mps2']:
        out.append('acceleration %.2f m/s^2' % stats['max_accel_mps2'])
    if stats['max_decel_mps2'] > vehicle['max_decel_mps2']:
        out.append('braking %.2f m/s^2' % stats['max_decel_mps2'])
    radius = stats['min_turn_radius_m']
    if radius is not None and radius < vehicle['min_turn_radius_m']:
        out.append('turning radius %.1f m' % radius)
    return out


def check(count, seed, small=False):
    """[{name, style, stats, violations}] of the first `count` worlds drawn from `seed`."""
    from satloc.sim.config import WorldError
    from satloc.worlds.draw import draw_params, draw_worlds
    rows = []
    with tempfile.TemporaryDirectory(prefix='satloc-feasible-') as folder:
        for k, path in enumerate(draw_worlds(count, seed, folder, small=small)):
            row = {'name': os.path.basename(path)[:-5], 'style': draw_params(seed, k)['style']}
            try:
                row['stats'], vehicle = world_stats(path)
                row['violations'] = violations(row['stats'], vehicle)
            except WorldError as e:
                row['stats'], row['violations'] = None, ['not built: %s' % e]
            rows.append(row)
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(prog='python3 -m satloc.worlds.feasible', description=__doc__.split('\n\n')[0])
    p.add_argument('--count', type=int, default=64)
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--small', action='store_true')
    p.add_argument('--json', help='also write the rows and the summary here')
    args = p.parse_args(argv)
    if args.count < 1:
        p.error('--count must be at least 1')
    rows = check(args.count, args.seed, args.small)
    for r in rows:
        s = r['stats'] or {}
        print('%s %-17s %6.1f deg/s %5.2f m/s^2 %8.0f m %s' % (
            r['name'], r['style'], s.get('max_yaw_rate_deg_s', math.nan), s.get('max_lateral_acc_mps2', math.nan),
            s.get('distance_m', math.nan), '; '.join(r['violations']) or 'feasible'))
    built = [r['stats'] for r in rows if r['stats']]
    summary = {'seed': args.seed, 'count': args.count, 'small': args.small,
               'feasible': sum(not r['violations'] for r in rows),
               'max_yaw_rate_deg_s': max((s['max_yaw_rate_deg_s'] for s in built), default=None),
               'max_lateral_acc_mps2': max((s['max_lateral_acc_mps2'] for s in built), default=None)}
    print('feasible: %d of %d drawn worlds (seed %d%s); largest yaw rate %s deg/s, lateral acceleration %s m/s^2'
          % (summary['feasible'], args.count, args.seed, ', small' if args.small else '',
             summary['max_yaw_rate_deg_s'], summary['max_lateral_acc_mps2']))
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({'summary': summary, 'worlds': rows}, f, indent=1)
    return 0 if summary['feasible'] == args.count else 1


if __name__ == '__main__':
    sys.exit(main())
