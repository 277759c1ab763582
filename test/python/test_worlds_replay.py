"""satloc.worlds.replay: the overrides it passes to bench/pf_replay.py, the worlds it takes from a
sweep folder, its judgement of each replayed run (the sweep's own rule) and the summaries side by
side. pf_replay itself is replaced by a stand-in that writes a known trajectory; the real one is
checked against the node in test_localize_chain.py."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, os.pardir, os.pardir, 'src'))

from satloc.tum import Trajectory, write_tum, yaw_quaternions  # noqa: E402
from satloc.worlds import judge, replay  # noqa: E402


def line(seconds, north_m=0.0):
    """A straight drive east at 10 m/s, `north_m` north of the x axis, at 10 Hz from t = 100 s."""
    t = np.arange(0.0, seconds, 0.1) + 100.0
    return Trajectory(t, np.c_[10.0 * (t - 100.0), np.full_like(t, north_m), np.zeros_like(t)],
                      yaw_quaternions(np.zeros_like(t)))


def sweep_folder(tmp_path, names=('world_000', 'world_001'), with_inputs=True, global_for=('world_000',)):
    """A finished sweep of straight drives: each world's result JSON, dataset and recorded inputs."""
    sweep = tmp_path / 'sweep'
    for name in names:
        dataset = tmp_path / 'data' / name
        dataset.mkdir(parents=True)
        write_tum(str(dataset / 'ground_truth.tum'), line(30.0))
        world = {'name': name, 'dataset': str(dataset), 'params': {'style': 'rural'}, 'vo_t_err_pct': 0.5,
                 'known': dict(judge.failed_run(), success=True, max_error_m=1.0, ate_rmse_m=0.5, heading_max_deg=0.5),
                 'global': judge.failed_run() if name in global_for else None,
                 'integrity': {'known': {k: 0.0 for k in judge.INTEGRITY_KEYS}}, 'error': None}
        sweep.mkdir(exist_ok=True)
        (sweep / (name + '.json')).write_text(json.dumps(world))
        for init in ('known', 'global') if name in global_for else ('known',):
            if with_inputs:
                d = sweep / 'runs' / name / init
                d.mkdir(parents=True)
                (d / 'pf_inputs.bag').write_bytes(b'')
    return sweep


def fake_pf_replay(off_m):
    """A stand-in for bench/pf_replay.py: writes a trajectory off_m(name, init) north of the truth."""
    calls = []

    def run(cmd, stdout=None, stderr=None):
        args = dict(zip(cmd[2::2], cmd[3::2]))
        calls.append(cmd)
        name = os.path.basename(os.path.dirname(os.path.dirname(args['--inputs'])))
        write_tum(os.path.join(args['--out'], 'trajectory_pf_online.tum'), line(30.0, off_m(name, args['--init'])))
        with open(os.path.join(args['--out'], 'metrics.json'), 'w', encoding='utf-8') as f:
            json.dump({'pf_online': {'radius95_exceed_pct': 7.0, 'silent_wrong_s': 0.0}}, f)
        return subprocess.CompletedProcess(cmd, 0)
    return run, calls


def test_overrides_take_the_pf_localizer_section_then_each_set(tmp_path):
    config = tmp_path / 'trial.yaml'
    config.write_text('pf_localizer:\n  fit_check: true\n  fit_recover_share: 0.5\nvisual_odometry:\n  car_check: true\n')
    assert replay.overrides(str(config), ['fit_radius_m=8']) == ['fit_check=true', 'fit_recover_share=0.5',
                                                                  'fit_radius_m=8']
    (tmp_path / 'vo.yaml').write_text('visual_odometry:\n  car_check: true\n')
    with pytest.raises(replay.ReplayError, match='no pf_localizer section'):
        replay.overrides(str(tmp_path / 'vo.yaml'), [])
    with pytest.raises(replay.ReplayError, match='NAME=VALUE'):
        replay.overrides(None, ['fit_check'])
    with pytest.raises(replay.ReplayError, match='missing.yaml'):
        replay.overrides(str(tmp_path / 'missing.yaml'), [])


def test_a_folder_without_worlds_or_without_the_asked_one_is_refused(tmp_path):
    with pytest.raises(replay.ReplayError, match='not a finished sweep'):
        replay.sweep_worlds(str(tmp_path))
    sweep = sweep_folder(tmp_path)
    assert [w['name'] for w in replay.sweep_worlds(str(sweep))] == ['world_000', 'world_001']
    assert [w['name'] for w in replay.sweep_worlds(str(sweep), ['world_001'])] == ['world_001']
    with pytest.raises(replay.ReplayError, match='world_009'):
        replay.sweep_worlds(str(sweep), ['world_009'])


def test_each_replayed_run_is_judged_by_the_sweeps_rule_beside_its_own_figures(tmp_path):
    sweep = sweep_folder(tmp_path)
    run, calls = fake_pf_replay(lambda name, init: 7.0 if name == 'world_001' else 1.0)
    worlds = replay.sweep_worlds(str(sweep))
    entries = [replay.replay_world(w, str(sweep), str(tmp_path / 'out'), ['fit_check=true'], run=run) for w in worlds]
    # world_000 replays known and global, world_001 known only; the overrides reach pf_replay.
    assert [(c[c.index('--init') + 1], c.count('--set')) for c in calls] == [('known', 1), ('global', 1), ('known', 1)]
    assert all(c[-2:] == ['--set', 'fit_check=true'] for c in calls)
    good, bad = entries
    assert good['known']['success'] and good['known']['max_error_m'] == pytest.approx(1.0)
    assert good['global']['converged_after_s'] == pytest.approx(0.0) and good['global']['success']
    assert not bad['known']['success'] and bad['known']['max_error_m'] == pytest.approx(7.0)
    assert bad['global'] is None and bad['problems'] == []
    assert bad['sweep']['known']['success']  # the sweep's own figure stays beside the replay's
    assert bad['integrity']['known']['radius95_exceed_pct'] == 7.0
    s = replay.compare(entries, None, {})
    assert s['replayed']['known_success_pct'] == pytest.approx(50.0)
    assert s['sweep']['known_success_pct'] == pytest.approx(100.0)
    assert s['replayed']['global_success_pct'] == pytest.approx(100.0) and s['baseline'] is None
    assert s['replayed']['worst'][0]['name'] == 'world_001'


def test_a_sweep_that_recorded_no_inputs_or_a_failed_replay_is_a_problem_not_a_figure(tmp_path):
    sweep = sweep_folder(tmp_path, names=('world_000',), with_inputs=False)
    run, calls = fake_pf_replay(lambda name, init: 0.0)
    entry = replay.replay_world(replay.sweep_worlds(str(sweep))[0], str(sweep), str(tmp_path / 'out'), [], run=run)
    assert calls == [] and not entry['known']['success']
    assert len(entry['problems']) == 2 and all('record-pf-inputs' in p for p in entry['problems'])
    sweep = sweep_folder(tmp_path / 'b', names=('world_000',), global_for=())

    def failing(cmd, stdout=None, stderr=None):
        return subprocess.CompletedProcess(cmd, 3)
    entry = replay.replay_world(replay.sweep_worlds(str(sweep))[0], str(sweep), str(tmp_path / 'out2'), [], run=failing)
    assert not entry['known']['success'] and 'exit 3' in entry['problems'][0]


def test_a_world_without_its_ground_truth_is_an_error_not_a_crash(tmp_path):
    sweep = sweep_folder(tmp_path, names=('world_000',), global_for=())
    os.remove(str(tmp_path / 'data' / 'world_000' / 'ground_truth.tum'))
    run, calls = fake_pf_replay(lambda name, init: 0.0)
    entry = replay.replay_world(replay.sweep_worlds(str(sweep))[0], str(sweep), str(tmp_path / 'out'), [], run=run)
    assert calls == [] and 'ground_truth.tum' in entry['error'] and not entry['known']['success']
