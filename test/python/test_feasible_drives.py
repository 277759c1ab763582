"""Feasible drives (issue 24): the measure of what a drive asks of a car (satloc.sim.feasibility),
the rounding of corners, and drives on every road source whose ground truth stays within the
vehicle limits; route.loops, 10 km drives and the error for a network too short."""
import copy
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.environ.get('SATLOC_SHARED_DATA', os.path.join(REPO, '..', 'shared', 'data'))
sys.path.insert(0, os.path.join(REPO, 'src'))

from satloc.sim.corners import GeometryError, round_corners  # noqa: E402
from satloc.sim.feasibility import KEYS, drive_stats, ground_truth_stats  # noqa: E402

from sim_marker import needs_sim  # noqa: E402

TINY_CAMERA = {'width': 64, 'height': 48, 'fx': 51.0, 'fy': 51.0, 'cx': 31.5, 'cy': 23.5,
               'baseline_m': 0.12, 'height_m': 1.7, 'pitch_deg': 0.0}


def circle(r, v, rate=10.0, seconds=20.0):
    t = np.arange(0.0, seconds, 1.0 / rate)
    a = v * t / r
    return t, np.c_[r * np.sin(a), r - r * np.cos(a), np.zeros_like(t)], a


# ----------------------------------------------------------------------------- the measure

def test_a_circle_at_constant_speed_gives_v2_over_r_and_v_over_r():
    t, xyz, yaw = circle(20.0, 10.0)
    s = drive_stats(t, xyz, yaw)
    assert set(s) == set(KEYS)
    assert s['frames'] == 200 and s['duration_s'] == pytest.approx(19.9)
    assert s['max_yaw_rate_deg_s'] == pytest.approx(math.degrees(10.0 / 20.0), rel=1e-6)
    # Speed from the chords of 0.05 rad steps: 1 - 0.05^2 / 24 of the arc's.
    assert s['max_lateral_acc_mps2'] == pytest.approx(10.0 ** 2 / 20.0, rel=2e-4)
    assert s['min_turn_radius_m'] == pytest.approx(20.0, rel=2e-4)
    assert s['max_speed_kph'] == pytest.approx(36.0, rel=2e-4)
    assert s['distance_m'] == pytest.approx(199.0, rel=2e-4)
    assert s['max_accel_mps2'] < 1e-6 and s['max_decel_mps2'] < 1e-6
    # Turning the other way (clockwise) gives the same magnitudes.
    mirrored = drive_stats(t, xyz * [1, -1, 1], -yaw)
    assert mirrored['max_yaw_rate_deg_s'] == pytest.approx(s['max_yaw_rate_deg_s'])
    assert mirrored['max_lateral_acc_mps2'] == pytest.approx(s['max_lateral_acc_mps2'])


def test_braking_and_a_yaw_jump_are_measured_over_half_a_second():
    # Straight east: 2 s at 15 m/s, braking at 3 m/s^2 to rest, 2 s standing, 1.5 m/s^2 away.
    t = np.arange(0.0, 14.0, 0.05)   # 20 Hz: the window is 10 steps
    v = np.piecewise(t, [t < 2, (t >= 2) & (t < 7), (t >= 7) & (t < 9), t >= 9],
                     [15.0, lambda x: 15.0 - 3.0 * (x - 2), 0.0, lambda x: 1.5 * (x - 9)])
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    yaw = np.zeros_like(t)
    yaw[150:] = math.radians(10.0)   # a 10 deg jump between two frames, standing still
    s = drive_stats(t, np.c_[x, np.zeros_like(x)], yaw)
    assert s['max_decel_mps2'] == pytest.approx(3.0, rel=0.02)
    assert s['max_accel_mps2'] == pytest.approx(1.5, rel=0.02)
    assert s['max_speed_kph'] == pytest.approx(54.0, rel=0.01)
    # 10 deg within one 0.5 s window: 20 deg/s, though it came in one 0.05 s step.
    assert s['max_yaw_rate_deg_s'] == pytest.approx(20.0, rel=1e-6)
    assert s['max_lateral_acc_mps2'] < 1e-9             # standing still: no centripetal acc
    assert s['min_turn_radius_m'] is None                 # never turned at speed


def test_ground_truth_stats_reads_the_datasets_tum_file(tmp_path):
    from satloc.tum import Trajectory, write_tum, yaw_quaternions
    t, xyz, yaw = circle(15.0, 6.0)
    write_tum(str(tmp_path / 'ground_truth.tum'), Trajectory(1e9 + t, xyz, yaw_quaternions(yaw)))
    got, want = ground_truth_stats(str(tmp_path)), drive_stats(t, xyz, yaw)
    for key in KEYS:
        assert got[key] == pytest.approx(want[key], rel=1e-5, abs=1e-4), key   # TUM keeps 6 decimals
    assert got['max_lateral_acc_mps2'] == pytest.approx(36.0 / 15.0, rel=1e-3)


# ----------------------------------------------------------------------------- corners

def _curvature(path, step=0.5):
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    s = np.arange(0.0, cum[-1], step)
    p = np.c_[np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])]
    d = np.gradient(p, axis=0)
    h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    return np.gradient(h) / np.hypot(d[:, 0], d[:, 1]), p


def test_corners_become_arcs_no_tighter_than_the_radius():
    # A right-angle junction corner, an OSM-like zigzag of 2 m and a 60 m bend sampled every 5 m.
    corner = np.array([[0.0, 0.0], [50.0, 0.0], [50.0, 50.0]])
    k, p = _curvature(round_corners(corner, 7.0)[0])
    assert np.max(np.abs(k)) <= 1 / 7.0 * 1.02
    # The arc is tangent to both legs and as tight as allowed: 7 (sqrt 2 - 1) m inside the vertex.
    assert np.min(np.hypot(*(p - [50.0, 0.0]).T)) == pytest.approx(7.0 * (math.sqrt(2) - 1), abs=0.05)
    zigzag = np.array([[0.0, 0.0], [30.0, 0.0], [32.0, 2.0], [34.0, 0.0], [60.0, 0.0]])
    assert np.max(np.abs(_curvature(round_corners(zigzag, 7.0)[0])[0])) <= 1 / 7.0 * 1.02
    a = np.arange(0.0, 2.5, 5.0 / 60.0)
    bend = np.c_[60 * np.sin(a), 60 - 60 * np.cos(a)]
    k, _ = _curvature(round_corners(bend, 7.0)[0])
    assert np.max(np.abs(k)) == pytest.approx(1 / 60.0, rel=0.03)   # keeps its own radius
    with pytest.raises(GeometryError):   # a hairpin narrower than the turning circle
        round_corners(np.array([[0.0, 0.0], [50.0, 0.0], [50.0, 6.0], [0.0, 6.0]]), 7.0)


# ----------------------------------------------------------------------------- drives

def _world(source, length, seed, **route):
    from satloc.sim.config import DEFAULTS, resolve_camera
    w = copy.deepcopy(DEFAULTS)
    w['seed'], w['_source'] = seed, 'test world'
    w['camera'] = resolve_camera(TINY_CAMERA, 'test')
    w['route'].update(length_m=length, **route)
    w['scenery'].update(trees_per_km=5, buildings_per_km=2, poles_per_km=2, bushes_per_km=2)
    if source.endswith(('.osm', '.bz2', '.pbf')):
        path = os.path.join(SHARED, 'osm', source)
        if not os.path.isfile(path):
            pytest.skip('shared data missing: %s' % path)
        w['roads'].update(source='osm', file=path)
    else:
        w['roads']['procedural']['style'] = source
    return w


def _ground_truth(w):
    xyz = np.array([T[:3, 3] for T in w.poses])
    yaw = np.array([math.atan2(T[1, 0], T[0, 0]) for T in w.poses])
    return drive_stats(w.times, xyz, yaw), xyz, yaw


def _within_limits(world, w):
    veh = world['vehicle']
    s, xyz, yaw = _ground_truth(w)
    print('%s seed %d: %.0f m, yaw rate %.1f deg/s, lateral %.2f, accel %.2f, decel %.2f m/s^2, radius %.1f m'
          % (world['roads']['file'] or world['roads']['procedural']['style'], world['seed'], s['distance_m'],
             s['max_yaw_rate_deg_s'], s['max_lateral_acc_mps2'], s['max_accel_mps2'], s['max_decel_mps2'],
             s['min_turn_radius_m'] or np.inf))
    assert s['max_yaw_rate_deg_s'] <= veh['max_yaw_rate_deg_s']
    assert s['max_lateral_acc_mps2'] <= veh['max_lateral_acc_mps2']
    assert s['max_accel_mps2'] <= veh['max_accel_mps2'] and s['max_decel_mps2'] <= veh['max_decel_mps2']
    assert s['min_turn_radius_m'] is None or s['min_turn_radius_m'] >= veh['min_turn_radius_m']
    # The car's path itself (every 0.5 m, wander included) never turns tighter.
    assert np.max(np.abs(w.path_curvature)) <= 1.0 / veh['min_turn_radius_m']
    assert s['distance_m'] == pytest.approx(world['route']['length_m'], rel=0.01)
    return s, xyz, yaw


def _distance_to_roads(net, xy):
    """Distance of each point to the nearest road centre line of the network."""
    segs = np.vstack([np.c_[e['points'][:-1], e['points'][1:]] for e in net.edges])
    a, ab = segs[:, :2], segs[:, 2:] - segs[:, :2]
    out = []
    for p in xy:
        t = np.clip(np.sum((p - a) * ab, 1) / np.maximum(np.sum(ab * ab, 1), 1e-12), 0, 1)
        out.append(np.min(np.hypot(*(a + t[:, None] * ab - p).T)))
    return np.array(out)


@needs_sim
@pytest.mark.parametrize('osm,length', [('West-Oakland.osm.bz2', 1500), ('small_area.osm', 120)])
@pytest.mark.parametrize('seed', [1, 2, 3])
def test_osm_drives_stay_within_the_vehicle_limits(osm, length, seed):
    from satloc.sim.builder import World
    world = _world(osm, length, seed)
    w = World(world)
    s, xyz, yaw = _within_limits(world, w)
    # Real junction turns were driven (so the limits were put to the test): the heading
    # swept more than a right angle, at more than 15 deg/s somewhere.
    assert np.ptp(np.unwrap(yaw)) > math.pi / 2 and s['max_yaw_rate_deg_s'] > 15.0
    # On the roads: within half a 7 m road of a centre line, corners' arcs included.
    assert np.max(_distance_to_roads(w.net, xyz[::2, :2])) < 3.5


@needs_sim
@pytest.mark.parametrize('style', ['rural', 'village', 'urban', 'mixed'])
@pytest.mark.parametrize('seed', [1, 2])
def test_procedural_drives_stay_within_the_vehicle_limits(style, seed):
    from satloc.sim.builder import World
    world = _world(style, 1500, seed, stops=0.4)
    w = World(world)
    _, xyz, _ = _within_limits(world, w)
    assert np.max(_distance_to_roads(w.net, xyz[::2, :2])) < 0.5 * 13.0   # within the widest street


@needs_sim
def test_tighter_vehicle_limits_are_obeyed_too():
    from satloc.sim.builder import World
    world = _world('urban', 800, 4)
    world['vehicle'].update(max_yaw_rate_deg_s=20.0, max_lateral_acc_mps2=1.5, max_accel_mps2=1.0,
                            max_decel_mps2=1.5, min_turn_radius_m=8.0)
    s, _, _ = _within_limits(world, World(world))
    assert s['max_yaw_rate_deg_s'] > 10.0   # it still turns at its junctions


def _revisits(xyz, gap_m=150.0, near_m=4.0, min_m=20.0):
    """Stretches (at least `min_m` long) where the car drives within `near_m` of where it
    was more than `gap_m` of driving earlier."""
    xy = xyz[:, :2]
    step = np.r_[0.0, np.hypot(*np.diff(xy, axis=0).T)]
    arc = np.cumsum(step)
    near = np.zeros(len(xy), bool)
    for i in range(len(xy)):
        earlier = arc < arc[i] - gap_m
        near[i] = np.any(earlier) and np.min(np.hypot(*(xy[earlier] - xy[i]).T)) < near_m
    runs, length = 0, 0.0
    for flag, ds in zip(near, step):
        length = length + ds if flag else 0.0
        if flag and length >= min_m and length - ds < min_m:
            runs += 1
    return runs


@needs_sim
@pytest.mark.parametrize('style,seed', [('village', 1), ('rural', 2), ('urban', 3)])
def test_route_loops_come_back_onto_earlier_roads(style, seed):
    from satloc.sim.builder import World
    looped = World(_world(style, 2000, seed, loops=2))
    _, xyz, _ = _within_limits(looped.world, looped)
    assert looped.revisits >= 2
    assert _revisits(xyz) >= 2
    if style != 'urban':   # without loops, the countryside's main road is never driven twice
        plain = World(_world(style, 2000, seed))
        assert _revisits(_ground_truth(plain)[1]) == 0


@needs_sim
def test_loops_on_a_network_without_cycles_is_a_clear_error(tmp_path):
    from satloc.sim.builder import World
    from satloc.sim.config import WorldError
    tum = tmp_path / 'drive.tum'
    tum.write_text(''.join('%.1f %.1f 0 0 0 0 0 1\n' % (i, 2.0 * i) for i in range(300)))
    world = _world('rural', 300, 1, loops=1)
    world['roads'].update(source='trajectory', file=str(tum))
    with pytest.raises(WorldError, match=r'route\.loops = 1: .* only 0 time'):
        World(world)


@needs_sim
def test_a_10_km_drive_builds_within_the_limits():
    import time
    from satloc.sim.builder import World
    t0 = time.time()
    world = _world('rural', 10000, 5, stops=0.3)
    w = World(world)
    print('10 km rural world built in %.1f s' % (time.time() - t0))
    _within_limits(world, w)
    assert time.time() - t0 < 60


@needs_sim
def test_a_network_too_short_for_the_route_names_the_longest_drive(tmp_path):
    from satloc.sim.builder import World
    from satloc.sim.config import WorldError
    world = _world('small_area.osm', 300, 1)   # 386 m of roads, many of them dead ends
    with pytest.raises(WorldError) as e:
        World(world)
    msg = str(e.value)
    assert 'route.length_m = 300 m does not fit the road network' in msg
    longest = float(msg.split('make (')[1].split(') is ')[1].split(' m')[0])
    assert 100 < longest < 300
    # A route of that longest length fits.
    World(_world('small_area.osm', math.floor(longest), 1))
    # The command line says the same, without a traceback.
    path = tmp_path / 'w.yaml'
    path.write_text(yaml.safe_dump({'roads': {'source': 'osm', 'file': world['roads']['file']},
                                    'route': {'length_m': 300}}))
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, 'src') + os.pathsep + os.environ.get('PYTHONPATH', ''))
    r = subprocess.run(['/usr/bin/python3', os.path.join(REPO, 'scripts', 'simulate'), '--quiet', '--world',
                        str(path), '--out', str(tmp_path / 'out')], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 2 and 'Traceback' not in r.stderr
    assert 'does not fit the road network' in r.stderr and 'longest drive' in r.stderr


@needs_sim
def test_simulate_writes_drive_stats_of_its_ground_truth(tmp_path):
    from satloc.sim.config import load_world
    from satloc.sim.simulate import simulate
    path = tmp_path / 'w.yaml'
    path.write_text(yaml.safe_dump({'seed': 2, 'roads': {'procedural': {'style': 'urban', 'extent_m': [500, 500]}},
                                    'route': {'length_m': 150, 'speed_kph': {'mean': 30, 'min': 20, 'max': 40}},
                                    'camera': TINY_CAMERA, 'satellite': {'margin_m': 15},
                                    'traffic': {'moving_per_km': 0, 'parked_per_km': 0}}))
    summary = simulate(load_world(path=str(path)), str(tmp_path / 'd'), progress=False, max_frames=40)
    stats = json.load(open(tmp_path / 'd' / 'drive_stats.json'))
    assert sorted(stats) == sorted(KEYS) and stats['frames'] == 40
    again = ground_truth_stats(str(tmp_path / 'd'))
    for key in KEYS:
        assert stats[key] == pytest.approx(again[key]), key
    assert summary['max_yaw_rate_deg_s'] == pytest.approx(stats['max_yaw_rate_deg_s'])
    assert summary['max_lateral_acc_mps2'] == pytest.approx(stats['max_lateral_acc_mps2'])
    assert 0 < stats['distance_m'] < 150
