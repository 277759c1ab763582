"""worlds draw and the world sweep (satloc.worlds, issue 12/24): the draw's determinism and
ranges, the CLI's errors, the judging of a run, the summary, resuming, and the Dask path
(the real runner and assembly, with the simulate/localize commands replaced by a fake)."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
sys.path.insert(0, os.path.join(REPO, 'src'))

from satloc.sim.config import load_world  # noqa: E402
from satloc.tum import Trajectory, write_tum, yaw_quaternions  # noqa: E402
from satloc.worlds import draw, judge, runner, sweep  # noqa: E402

SHARED = os.environ.get('SATLOC_SHARED_DATA', os.path.join(REPO, '..', 'shared', 'data'))
needs_shared = pytest.mark.skipif(not os.path.isdir(SHARED) and not os.environ.get('SATLOC_STRICT_TESTS'),
                                  reason='shared data missing: %s' % SHARED)


def run_worlds(*args):
    env = dict(os.environ, SATLOC_SHARED_DATA=SHARED)
    return subprocess.run(['/usr/bin/python3', os.path.join(REPO, 'scripts', 'worlds'), *args],
                          capture_output=True, text=True, env=env, timeout=120)


# ----------------------------------------------------------------------------- the draw

@needs_shared
def test_the_same_seed_gives_byte_identical_files_and_another_seed_other_ones(tmp_path):
    for name, seed in (('a', 5), ('b', 5), ('c', 6)):
        r = run_worlds('draw', '--count', '6', '--seed', str(seed), '--out', str(tmp_path / name))
        assert r.returncode == 0, r.stderr
    files = sorted(os.listdir(tmp_path / 'a'))
    assert files == ['world_%03d.yaml' % i for i in range(6)]
    for f in files:
        a, b, c = ((tmp_path / d / f).read_bytes() for d in 'abc')
        assert a == b
        assert a != c
    # World k does not depend on --count: a shorter draw is a prefix of a longer one.
    assert run_worlds('draw', '--count', '2', '--seed', '5', '--out', str(tmp_path / 'd')).returncode == 0
    assert (tmp_path / 'd' / 'world_001.yaml').read_bytes() == (tmp_path / 'a' / 'world_001.yaml').read_bytes()


def test_every_drawn_value_is_within_its_range_over_200_draws():
    seen = {key: set() for key in draw.CHOICES}
    for index in range(200):
        p = draw.draw_params(3, index)
        for key, (low, high) in draw.RANGES.items():
            assert low <= p[key] <= high, (index, key, p[key])
            assert isinstance(p[key], int) == (key in draw.INTEGER), key
        for key, options in draw.CHOICES.items():
            assert p[key] in options, (key, p[key])
            seen[key].add(p[key])
        assert p['route.speed_kph.min'] <= p['route.speed_kph.mean'] <= p['route.speed_kph.max']
        grade = 2 * math.pi * p['terrain.hill_amplitude_m'] / p['terrain.hill_wavelength_m']
        assert grade <= draw.MAX_GRADE + 1e-3
        cap = draw.ROUTE_CAP_M.get(p['style'], 5000)
        assert min(2000, cap / 2) - 5 <= draw.route_length(p) <= cap
        assert draw.route_loops(p) == min(p['route.loops'], draw.LOOPS_CAP.get(p['style'], 2))
        assert draw.route_loops(p, small=True) == 0
        small = draw.route_length(p, small=True)
        assert small <= min(cap, draw.SMALL_LENGTH_M[1])
        if p['style'] not in draw.ROUTE_CAP_M:
            assert draw.SMALL_LENGTH_M[0] <= small
    # Every style, preset, rate and guard-rail choice comes up.
    assert all(seen[key] == set(options) for key, options in draw.CHOICES.items()), seen
    # The draw spans its ranges, not a corner of them.
    values = np.array([[draw.draw_params(3, i)[k] for k in ('markings.density', 'satellite.blur_px')]
                       for i in range(200)])
    assert values[:, 0].min() < 0.1 and values[:, 0].max() > 0.9
    assert values[:, 1].min() < 0.7 and values[:, 1].max() > 2.3


@needs_shared
@pytest.mark.parametrize('small', [False, True])
def test_every_drawn_file_loads_with_the_drawn_values(tmp_path, small):
    paths = draw.draw_worlds(30, 11, str(tmp_path), small=small, shared=SHARED)
    for index, path in enumerate(paths):
        text = open(path, encoding='utf-8').read()
        assert text.startswith('# satloc worlds draw --seed 11%s: world %d (world_%03d)'
                               % (' --small' if small else '', index, index))
        world = load_world(path=path)
        p = draw.draw_params(11, index)
        assert world['seed'] == p['seed']
        assert world['terrain']['hill_amplitude_m'] == p['terrain.hill_amplitude_m']
        assert world['satellite']['changes']['parked_moved'] == p['satellite.changes.parked_moved']
        assert world['lighting']['sun_azimuth_deg'] == p['lighting.sun_azimuth_deg']
        assert world['route']['rate_hz'] == p['route.rate_hz']
        assert world['route']['length_m'] == draw.route_length(p, small)
        if p['style'] in draw.FILE_STYLES:
            assert os.path.isabs(world['roads']['file']) and os.path.isfile(world['roads']['file'])
        else:
            assert world['roads']['procedural']['style'] == p['style']
        from satloc.sim.config import CAMERA_PRESETS
        preset = CAMERA_PRESETS[p['camera.preset']]
        assert world['route']['loops'] == draw.route_loops(p, small)
        if small:
            assert world['camera'] == draw.small_camera(p['camera.preset'])
        else:
            assert world['camera'] == preset


def _why_no_sim():
    try:
        from satloc.sim.native import load
        load()
    except ImportError as e:
        return str(e)
    return None


@needs_shared
@pytest.mark.skipif(_why_no_sim() is not None and not os.environ.get('SATLOC_STRICT_TESTS'),
                    reason=str(_why_no_sim()))
@pytest.mark.parametrize('style', sorted(draw.FILE_STYLES))
def test_the_real_networks_fit_the_drawn_routes(tmp_path, style):
    # ROUTE_CAP_M and LOOPS_CAP were measured with simulate's route search: its first three drawn
    # worlds of each real network (seed 1), full and small, must find their route.
    from satloc.sim.builder import World
    indices = [i for i in range(200) if draw.draw_params(1, i)['style'] == style][:3]
    for index in indices:
        for small in (False, True):
            path = tmp_path / ('%d_%d.yaml' % (index, small))
            path.write_text(yaml.safe_dump(draw.world_doc(draw.draw_params(1, index), small, SHARED)))
            world = World(load_world(path=str(path)))
            driven = np.sum(np.hypot(*np.diff(np.array([T[:2, 3] for T in world.poses]), axis=0).T))
            assert driven >= 0.9 * draw.route_length(draw.draw_params(1, index), small), (index, small)


def test_the_small_camera_is_the_preset_scaled_down():
    bb = draw.small_camera('bumblebee2')   # 1024x768, fx 817, cx 511.5: scaled by 320 / 1024
    assert (bb['width'], bb['height']) == (320, 240)
    assert bb['fx'] == pytest.approx(817 * 0.3125, abs=1e-3) and bb['cx'] == pytest.approx(159.5)
    assert bb['baseline_m'] == 0.12 and bb['height_m'] == 1.7
    kitti = draw.small_camera('kitti')     # 1242x375: kept 160 px high
    assert kitti['height'] == 160 and kitti['width'] == round(1242 * 160 / 375)


def test_a_small_drive_lasts_long_enough_to_judge():
    p = dict(draw.draw_params(3, 0), style='rural')
    p['route.speed_kph.mean'] = 72                       # 20 m/s
    p['route.length_m'] = 2000                           # share 0: the shortest drive, 12 s
    assert draw.route_length(p, small=True) == 240
    p['route.length_m'] = 5000                           # share 1: 18 s, but at most 300 m
    assert draw.route_length(p, small=True) == 300
    p['route.speed_kph.mean'] = 20                       # 12 s at 5.6 m/s: at least 150 m
    p['route.length_m'] = 2000
    assert draw.route_length(p, small=True) == 150


@pytest.mark.parametrize('args,message', [
    (['--count', '0'], '--count must be at least 1'),
    (['--count', 'x'], "invalid int value: 'x'"),
])
def test_a_bad_count_is_a_clear_error(tmp_path, args, message):
    r = run_worlds('draw', *args, '--seed', '1', '--out', str(tmp_path / 'w'))
    assert r.returncode == 2
    assert message in r.stderr and 'worlds draw: error:' in r.stderr and 'Traceback' not in r.stderr
    assert not (tmp_path / 'w').exists()


def test_a_bad_out_is_a_clear_error(tmp_path):
    (tmp_path / 'file').write_text('x')
    r = run_worlds('draw', '--count', '1', '--seed', '1', '--out', str(tmp_path / 'file'))
    assert r.returncode == 2 and 'worlds: error: --out %s: exists and is not a folder' % (tmp_path / 'file') \
        in r.stderr and 'Traceback' not in r.stderr
    r = run_worlds('draw', '--count', '1', '--seed', '1', '--out', str(tmp_path / 'file' / 'sub'))
    assert r.returncode == 2 and 'worlds: error: --out' in r.stderr and 'Traceback' not in r.stderr


def test_a_missing_shared_file_is_named(tmp_path):
    p = next(draw.draw_params(1, i) for i in range(100) if draw.draw_params(1, i)['style'] == 'osm_small_area')
    with pytest.raises(draw.DrawError, match='small_area.osm .*SATLOC_SHARED_DATA'):
        draw.world_doc(p, shared=str(tmp_path / 'nothing'))


# ----------------------------------------------------------------------------- judging

def line(seconds, rate=10.0, speed=10.0):
    """A straight drive east at `speed` m/s."""
    t = np.arange(0.0, seconds, 1.0 / rate) + 100.0
    xyz = np.c_[speed * (t - 100.0), np.zeros_like(t), np.zeros_like(t)]
    return Trajectory(t, xyz, yaw_quaternions(np.zeros_like(t)))


def offset(gt, error_of_t, heading_deg_of_t=lambda t: 0.0):
    """gt shifted north by error_of_t(t) m and turned by heading_deg_of_t(t) (t from the start)."""
    t = gt.stamps - gt.stamps[0]
    pos = gt.positions + np.c_[np.zeros_like(t), [error_of_t(x) for x in t], np.zeros_like(t)]
    return Trajectory(gt.stamps, pos, yaw_quaternions(np.radians([heading_deg_of_t(x) for x in t])))


def test_a_known_start_is_judged_after_its_10_s_grace():
    gt = line(30.0)
    # 8 m off during the start transient, 2 m after: metrics.json would say max 8 m.
    w = judge.run_figures(gt, offset(gt, lambda t: 8.0 if t < 10.0 else 2.0, lambda t: 1.0), 'known')
    assert w['success'] and w['max_error_m'] == pytest.approx(2.0) and w['ate_rmse_m'] == pytest.approx(2.0)
    assert w['heading_max_deg'] == pytest.approx(1.0) and w['converged_after_s'] == pytest.approx(10.0)
    # 6 m at t = 20 s fails, and says where.
    w = judge.run_figures(gt, offset(gt, lambda t: 6.0 if abs(t - 20.0) < 0.05 else 1.0), 'known')
    assert not w['success'] and w['max_error_m'] == pytest.approx(6.0)
    assert w['where']['t_s'] == pytest.approx(20.0) and w['where']['distance_m'] == pytest.approx(200.0)
    # A heading 4 deg off after the grace fails too.
    w = judge.run_figures(gt, offset(gt, lambda t: 1.0, lambda t: 4.0 if t > 15 else 0.0), 'known')
    assert not w['success'] and w['heading_max_deg'] == pytest.approx(4.0)
    # A drive shorter than the grace leaves nothing to judge: no figures, not a success.
    w = judge.run_figures(line(8.0), offset(line(8.0), lambda t: 0.1), 'known')
    assert not w['success'] and w['max_error_m'] is None


def test_a_global_start_must_converge_within_60_s():
    gt = line(100.0)
    w = judge.run_figures(gt, offset(gt, lambda t: 30.0 if t < 45.0 else 1.5), 'global')
    assert w['success'] and w['converged_after_s'] == pytest.approx(45.0) and w['max_error_m'] == pytest.approx(1.5)
    w = judge.run_figures(gt, offset(gt, lambda t: 30.0 if t < 70.0 else 1.5), 'global')
    assert not w['success'] and w['converged_after_s'] == pytest.approx(70.0)
    w = judge.run_figures(gt, offset(gt, lambda t: 30.0), 'global')
    assert not w['success'] and w['converged_after_s'] is None and w['max_error_m'] is None


def _world(name, known, glob=None, error=None, **params):
    base = {'style': 'rural', 'camera.preset': 'kitti', 'route.rate_hz': 10, 'route.speed_kph.min': 30,
            'route.speed_kph.mean': 40, 'route.speed_kph.max': 50, 'markings.density': 0.5}
    base.update(params)
    return {'name': name, 'params': base, 'known': known, 'global': glob, 'error': error, 'vo_t_err_pct': 1.0}


def _w(ate, mx, ok):
    return {'ate_rmse_m': ate, 'max_error_m': mx, 'heading_max_deg': 1.0, 'converged_after_s': 0.0,
            'success': ok, 'where': {'t_s': 42.0, 'distance_m': 420.0}}


def test_the_summary_of_hand_made_worlds():
    worlds = [_world('a', _w(1.0, 2.0, True), _w(1.0, 2.0, True)),
              _world('b', _w(2.0, 6.0, False), markings_density=0.03),
              _world('c', _w(3.0, 3.0, True)),
              _world('d', _w(4.0, 9.0, False), _w(9.0, 30.0, False), **{'markings.density': 0.03}),
              _world('e', judge.failed_run(), error='simulate failed (exit 2): no feasible route')]
    s = judge.summary(worlds, draw.RANGES)
    assert s['known_success_pct'] == pytest.approx(40.0)       # 2 of 5 (e did not run: a failure)
    assert s['global_success_pct'] == pytest.approx(50.0)      # 1 of 2
    assert s['ate_p50_m'] == pytest.approx(2.5)                # of 1, 2, 3, 4 (e has none)
    assert s['ate_p90_m'] == pytest.approx(3.7)
    assert s['max_p50_m'] == pytest.approx(4.5)                # of 2, 6, 3, 9
    assert s['max_p90_m'] == pytest.approx(8.1)
    assert [w['name'] for w in s['worst']] == ['e', 'd', 'b']
    assert 'no feasible route' in s['worst'][0]['why']
    assert 'max 9.0 m at 420 m (t 42 s)' in s['worst'][1]['why']
    assert 'global start: max 30.0 m after converging at 0 s' in s['worst'][1]['why']
    assert 'global start' not in s['worst'][2]['why']         # b had no global run
    lost = _world('f', _w(1.0, 6.0, False), judge.failed_run())
    late = _world('g', _w(1.0, 6.0, False), dict(_w(1.0, 2.0, False), converged_after_s=75.0))
    assert 'global start: never converged' in judge.why(lost, draw.RANGES)
    assert 'global start: converged after 75 s' in judge.why(late, draw.RANGES)
    assert 'markings.density 0.03 (low)' in s['worst'][1]['why']


# ----------------------------------------------------------------------------- the runner, resume, Dask

GT_SECONDS = 30.0


def fake_command(cmd, log_path, timeout_s):
    """Stands in for simulate and localize: writes the files they would, with known errors:
    world_001's known run is 4 m off (the worst, still within 5 m), the others 1 m. Each call
    leaves a line in calls.txt beside the results, to count them across processes."""
    with open(log_path, 'w') as f:
        f.write(' '.join(cmd) + '\n')
    results = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(log_path))))
    with open(os.path.join(results, 'calls.txt'), 'a') as f:
        f.write('%s %s %d\n' % (os.path.basename(cmd[1]), cmd[cmd.index('--out') + 1], os.getpid()))
    out = cmd[cmd.index('--out') + 1]
    os.makedirs(out, exist_ok=True)
    gt = line(GT_SECONDS)
    if cmd[1].endswith('simulate'):
        write_tum(os.path.join(out, 'ground_truth.tum'), gt)
        open(os.path.join(out, 'drive.bag'), 'w').close()
        with open(os.path.join(out, 'drive_stats.json'), 'w') as f:
            json.dump({'max_yaw_rate_deg_s': 12.5, 'max_lateral_acc_mps2': 1.25}, f)
        return 0
    if os.environ.get('FAKE_INTERRUPT') and 'world_001' in out:
        return 130
    err = 4.0 if 'world_001' in out and out.endswith('known') else 1.0
    write_tum(os.path.join(out, 'trajectory_pf_online.tum'), offset(gt, lambda t: err))
    with open(os.path.join(out, 'metrics.json'), 'w') as f:
        json.dump({'vo': {'kitti_t_err_pct': 0.75}, 'pf_online': {'silent_wrong_s': err, 'radius95_median_m': 2.0}}, f)
    with open(os.path.join(out, 'run.json'), 'w') as f:
        json.dump({'interrupted': False}, f)
    return 0


def _jobs(tmp_path, count=3):
    # The Dask workers are other processes, which cannot import this test module.
    import cloudpickle
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    return sweep.plan(7, count, True, str(tmp_path / 'data'), str(tmp_path / 'results'), shared=SHARED)


def _calls(tmp_path):
    path = tmp_path / 'results' / 'worlds' / '7-small' / 'calls.txt'
    return path.read_text().splitlines() if path.exists() else []


def test_a_config_goes_to_every_run_and_into_the_runs_stamp_only(tmp_path):
    config = tmp_path / 'trial.yaml'
    config.write_text('visual_odometry: {car_check: true}\n')
    plain = sweep.plan(3, 2, True, str(tmp_path / 'data'), str(tmp_path / 'res'))
    trial = sweep.plan(3, 2, True, str(tmp_path / 'data'), str(tmp_path / 'res'), config=str(config))
    assert '--config' not in runner.localize_cmd(plain[0], 'known')
    assert runner.localize_cmd(trial[0], 'known')[-2:] == ['--config', str(config)]
    # The same drives serve both; their runs are told apart.
    assert runner._stamp(plain[0]) == runner._stamp(trial[0])
    assert runner._run_stamp(plain[0]) != runner._run_stamp(trial[0])
    assert trial[0]['config_sha256'] in runner._run_stamp(trial[0])
    # A result of the plain sweep is not one of the trial's.
    os.makedirs(os.path.dirname(plain[0]['result']), exist_ok=True)
    with open(plain[0]['result'], 'w') as f:
        json.dump({'world_sha256': plain[0]['world_sha256'], 'code': plain[0]['code'], 'config_sha256': None}, f)
    assert sweep.read_result(plain[0]) is not None and sweep.read_result(trial[0]) is None


def test_the_commands_get_no_fixed_ros_master(monkeypatch):
    monkeypatch.setenv('SATLOC_LOCALIZE_PORT', '11311')
    monkeypatch.setenv('ROS_MASTER_URI', 'http://127.0.0.1:11311')
    env = runner.command_env()
    assert 'SATLOC_LOCALIZE_PORT' not in env and 'ROS_MASTER_URI' not in env
    job = {'dataset': '/d', 'runs': '/r'}
    assert runner.localize_cmd(job, 'global')[-2:] == ['--duration', '180']
    assert runner.localize_cmd(job, 'known')[2:] == ['--dataset', '/d', '--out', '/r/known', '--init', 'known',
                                                      '--lockstep', '--no-mapper', '--record-pf-inputs',
                                                      '--quiet']


@needs_shared
def test_an_interrupted_world_leaves_no_result_and_a_rerun_skips_the_done_ones(tmp_path, monkeypatch):
    jobs = _jobs(tmp_path, 2)
    runner.run_world(jobs[0], run_cmd=fake_command)
    monkeypatch.setenv('FAKE_INTERRUPT', '1')
    with pytest.raises(runner.Interrupted):
        runner.run_world(jobs[1], run_cmd=fake_command)
    assert sweep.read_result(jobs[0]) is not None and sweep.read_result(jobs[1]) is None
    # The judged world's bag is gone (the ground truth stays); the interrupted one's is kept for the re-run.
    assert not os.path.exists(os.path.join(jobs[0]['dataset'], 'drive.bag'))
    assert os.path.isfile(os.path.join(jobs[0]['dataset'], 'ground_truth.tum'))
    assert os.path.isfile(os.path.join(jobs[1]['dataset'], 'drive.bag'))
    assert len(_calls(tmp_path)) == 5            # world_000: simulate, known, global; world_001: simulate, known
    monkeypatch.delenv('FAKE_INTERRUPT')
    log = []
    sweep.run_pending(jobs, run_cmd=fake_command, log=log.append, workers=1)
    calls = _calls(tmp_path)[5:]
    # Only world_001's localize ran again: world_000 was done, world_001's dataset was finished.
    assert len(calls) == 1 and calls[0].startswith('localize') and 'world_001' in calls[0], calls
    assert any('world_000 is done' in x for x in log)
    # A world whose YAML changed, or that another commit made, is not done any more.
    assert sweep.read_result(dict(jobs[0], world_sha256='0' * 64)) is None
    assert sweep.read_result(dict(jobs[0], code='another commit')) is None
    assert jobs[0]['code'] == subprocess.run(['git', '-C', REPO, 'rev-parse', 'HEAD'], capture_output=True,
                                             text=True).stdout.strip()


@needs_shared
def test_an_interrupted_sweep_writes_the_summary_of_the_worlds_done(tmp_path, monkeypatch, capsys):
    """Ctrl-C (or SIGTERM) after world_000 of 3: exit 130, and worlds.json holds that world
    alone, with 'count' 3; interrupted before any world, no worlds.json."""
    def one_then_interrupt(jobs, scheduler=None, workers=1):
        runner.run_world(jobs[0], run_cmd=fake_command)
        raise KeyboardInterrupt

    args = ['--seed', '7', '--count', '3', '--small', '--data', str(tmp_path / 'data'),
            '--results', str(tmp_path / 'results')]
    monkeypatch.setattr(sweep, 'run_pending', one_then_interrupt)
    assert sweep.main(args) == 130
    doc = json.loads((tmp_path / 'results' / 'worlds.json').read_text())
    assert doc['count'] == 3 and [w['name'] for w in doc['worlds']] == ['world_000']
    assert doc['summary']['known_success_pct'] == pytest.approx(100.0)
    assert (tmp_path / 'results' / 'worlds.png').is_file()
    assert 'interrupted with 1 of 3 worlds done' in capsys.readouterr().err

    def interrupt(jobs, scheduler=None, workers=1):
        raise KeyboardInterrupt
    monkeypatch.setattr(sweep, 'run_pending', interrupt)
    args[args.index('--results') + 1] = str(tmp_path / 'other')
    assert sweep.main(args) == 130
    assert not (tmp_path / 'other' / 'worlds.json').exists()
    assert 'interrupted with 0 of 3 worlds done' in capsys.readouterr().err


@needs_shared
def test_the_dask_sweep_runs_the_real_runner_and_assembles_worlds_json(tmp_path):
    jobs = _jobs(tmp_path, 3)
    assert sweep.run_pending(jobs, workers=2, run_cmd=fake_command, log=lambda x: None) == {}
    calls = _calls(tmp_path)
    assert len(calls) == 3 + 3 + 1   # three simulates, three known runs, world_000's global
    # ... in the LocalCluster's worker process, not here.
    assert {int(c.split()[-1]) for c in calls} - {os.getpid()} == {int(c.split()[-1]) for c in calls}
    doc, missing = sweep.assemble(7, jobs, small=True)
    assert missing == []
    assert set(doc) == {'seed', 'count', 'worlds', 'summary'} and doc['seed'] == 7 and doc['count'] == 3
    assert set(doc['summary']) == {'known_success_pct', 'global_success_pct', 'ate_p50_m', 'ate_p90_m',
                                   'max_p50_m', 'max_p90_m', 'worst', 'integrity'}
    w0, w1, w2 = doc['worlds']
    assert set(w0) == {'name', 'params', 'frames', 'distance_m', 'max_yaw_rate_deg_s', 'max_lateral_acc_mps2',
                       'vo_t_err_pct', 'known', 'global', 'integrity'}
    assert set(w0['integrity']) == {'known', 'global'} and set(w1['integrity']) == {'known'}
    assert set(w0['integrity']['known']) == set(judge.INTEGRITY_KEYS)
    assert w1['integrity']['known']['silent_wrong_s'] == 4.0 and w1['integrity']['known']['lost_pct'] is None
    assert doc['summary']['integrity']['silent_wrong_s_max'] == 4.0
    assert doc['summary']['integrity']['radius95_median_m_p50'] == 2.0
    assert doc['summary']['integrity']['radius95_exceed_pct_max'] is None
    assert set(w0['known']) == set(judge.W_KEYS) and w1['global'] is None and w0['global']['success']
    assert w0['frames'] == 300 and w0['distance_m'] == pytest.approx(299.0)
    assert w0['max_yaw_rate_deg_s'] == 12.5 and w0['vo_t_err_pct'] == 0.75
    assert w0['params'] == draw.params_of(7, 0, small=True)
    assert w0['known']['max_error_m'] == pytest.approx(1.0) and w0['known']['success']
    assert w1['known']['max_error_m'] == pytest.approx(4.0) and w1['known']['success']   # 4 m <= 5 m
    assert doc['summary']['known_success_pct'] == pytest.approx(100.0)
    assert doc['summary']['worst'][0]['name'] == 'world_001'
    # A second sweep has nothing to do.
    assert sweep.run_pending(jobs, workers=1, run_cmd=fake_command, log=lambda x: None) == {}
    assert len(_calls(tmp_path)) == 7
    from satloc.worlds.plot import plot_worlds
    plot_worlds(doc, str(tmp_path / 'worlds.png'))
    assert (tmp_path / 'worlds.png').stat().st_size > 10000


@needs_shared
def test_a_users_scheduler_runs_the_worlds_and_stays_up(tmp_path):
    from distributed import Client, LocalCluster
    jobs = _jobs(tmp_path, 2)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        assert sweep.run_pending(jobs, scheduler=cluster.scheduler_address, run_cmd=fake_command,
                                 log=lambda x: None) == {}
        assert all(sweep.read_result(j) is not None for j in jobs)
        with Client(cluster.scheduler_address) as client:   # the sweep closed its client only
            assert client.submit(sum, [1, 2]).result() == 3


def test_a_command_does_not_outlive_the_process_that_started_it(tmp_path):
    # A Dask worker closed by its nanny takes its simulate or localize with it.
    import threading
    import time
    marker = 'sleep 47.%d' % os.getpid()
    pid = os.fork()
    if pid == 0:
        threading.Thread(target=runner.run_command, args=(marker.split(), str(tmp_path / 'log'), 60),
                         daemon=True).start()
        time.sleep(1.0)
        os._exit(0)
    os.waitpid(pid, 0)
    time.sleep(0.5)
    left = subprocess.run(['pgrep', '-f', marker + '$'], capture_output=True, text=True).stdout.split()
    for p in left:
        os.kill(int(p), 9)
    assert (tmp_path / 'log').exists() and left == []


def test_feasibility_check_names_each_broken_limit():
    from satloc.sim.config import DEFAULTS
    from satloc.worlds.feasible import violations
    vehicle = DEFAULTS['vehicle']
    ok = {'max_yaw_rate_deg_s': 44.9, 'max_lateral_acc_mps2': 2.99, 'max_accel_mps2': 2.5,
          'max_decel_mps2': 4.0, 'min_turn_radius_m': 5.0}
    assert violations(ok, vehicle) == []
    assert violations(dict(ok, min_turn_radius_m=None), vehicle) == []   # a straight drive
    bad = {'max_yaw_rate_deg_s': 50.0, 'max_lateral_acc_mps2': 3.2, 'max_accel_mps2': 2.6,
           'max_decel_mps2': 4.5, 'min_turn_radius_m': 4.0}
    assert violations(bad, vehicle) == ['yaw rate 50.0 deg/s', 'lateral acceleration 3.20 m/s^2',
                                        'acceleration 2.60 m/s^2', 'braking 4.50 m/s^2', 'turning radius 4.0 m']


def test_feasibility_check_builds_drawn_small_worlds_within_the_limits():
    from satloc.worlds.feasible import check
    rows = check(3, 24, small=True)
    assert [r['name'] for r in rows] == ['world_000', 'world_001', 'world_002']
    for r in rows:
        assert r['violations'] == [], r
        assert r['stats']['frames'] > 50 and r['stats']['distance_m'] > 100
