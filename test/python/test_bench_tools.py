"""The end-to-end benchmark's collector (bench/e2e_collect.py), the table of make bench
(tools/bench_table.py) and make dataset (tools/dataset.sh), on cases with known answers."""
import json
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
sys.path.insert(0, os.path.join(REPO, 'bench'))
sys.path.insert(0, os.path.join(REPO, 'tools'))

import bench_table  # noqa: E402
import e2e_collect  # noqa: E402


def _metrics(ate, runtime=None):
    return {'dataset': 'd', 'frames': 1000, 'distance_m': 1000.0, 'init': 'known',
            'vo': {'kitti_t_err_pct': 0.3, 'lost_frames': 0},
            'pf_online': {'ate_rmse_m': ate, 'max_error_m': 2.0, 'heading_max_deg': 1.0, 'converged_after_s': 0.0},
            'pf_smoothed': {'ate_rmse_m': 1.0},
            'runtime': runtime if runtime is not None else {'wall_s': None, 'realtime_factor': None,
                                                            'dropped_frames': None}}


def _run(folder, metrics, timing):
    folder.mkdir(parents=True)
    (folder / 'metrics.json').write_text(json.dumps(metrics))
    (folder / 'timing.json').write_text(json.dumps(timing))


def test_collect_completes_the_runtime_from_timing_and_nulls_the_runs_not_made(tmp_path):
    _run(tmp_path / 'demo', _metrics(0.5), {'wall_s': 200.0, 'realtime_factor': 0.5, 'dropped_frames': 0})
    # a figure metrics.json has is kept, a null one is filled
    _run(tmp_path / 'global_demo', _metrics(0.7, {'wall_s': 190.0, 'realtime_factor': None, 'dropped_frames': 0}),
         {'wall_s': 999.0, 'realtime_factor': 0.52, 'dropped_frames': 3})
    out = tmp_path / 'e2e.json'
    assert e2e_collect.main(['--runs', str(tmp_path), '--out', str(out), 'demo', 'global_demo']) == 0
    e2e = json.loads(out.read_text())
    assert sorted(e2e) == sorted(e2e_collect.E2E_KEYS)
    assert e2e['paper_2km_lockstep'] is None and e2e['paper_2km_rate1'] is None
    assert e2e['demo']['runtime'] == {'wall_s': 200.0, 'realtime_factor': 0.5, 'dropped_frames': 0}
    assert e2e['global_demo']['runtime'] == {'wall_s': 190.0, 'realtime_factor': 0.52, 'dropped_frames': 0}
    assert e2e['demo']['pf_online']['ate_rmse_m'] == 0.5


def test_collect_names_a_missing_file_and_an_unknown_key(tmp_path, capsys):
    (tmp_path / 'demo').mkdir()
    (tmp_path / 'demo' / 'metrics.json').write_text(json.dumps(_metrics(0.5)))
    assert e2e_collect.main(['--runs', str(tmp_path), '--out', str(tmp_path / 'e.json'), 'demo']) == 2
    assert 'timing.json: cannot read' in capsys.readouterr().err
    assert e2e_collect.main(['--runs', str(tmp_path), '--out', str(tmp_path / 'e.json'), 'demo_fast']) == 2
    assert "unknown run key(s) demo_fast" in capsys.readouterr().err
    assert not (tmp_path / 'e.json').exists()


def test_table_shows_every_file_with_its_bounds_and_the_derived_e2e_figures(tmp_path):
    (tmp_path / 'pf.json').write_text(json.dumps({'ms_median_2000': 4.5, 'ms_median_global': 250.0,
                                                  'particles_global': 50000}))
    lockstep, rate1 = _metrics(1.0, {'realtime_factor': 1.3}), _metrics(1.5, {'dropped_frames': 10})
    (tmp_path / 'e2e.json').write_text(json.dumps({'demo': _metrics(0.5), 'paper_2km_lockstep': lockstep,
                                                   'paper_2km_rate1': rate1, 'global_demo': None}))
    (tmp_path / 'broken.json').write_text('{')
    rows = {}
    for line in bench_table.table(str(tmp_path)).splitlines()[1:]:
        parts = line.split()
        rows[(parts[0], parts[1])] = line
    assert rows[('pf.json', 'ms_median_2000')].rstrip().endswith('ok')
    assert rows[('pf.json', 'ms_median_global')].rstrip().endswith('NOT MET')
    assert '<= 200 (issue 8)' in rows[('pf.json', 'ms_median_global')]
    assert rows[('pf.json', 'particles_global')].rstrip().endswith('ok')
    # 10 of 1000 frames dropped = 1 % (<= 2 %); ATE 1.5 over 1.0 = 1.5x (> 1.2x)
    dropped = rows[('e2e.json', 'paper_2km_rate1.runtime.dropped_pct')]
    assert ' 1 ' in dropped and dropped.rstrip().endswith('ok')
    ratio = rows[('e2e.json', 'paper_2km_rate1.pf_online.ate_rmse_over_lockstep')]
    assert ' 1.5 ' in ratio and ratio.rstrip().endswith('NOT MET')
    assert rows[('e2e.json', 'paper_2km_lockstep.runtime.realtime_factor')].rstrip().endswith('ok')
    # a run not made (QUICK) is one row, without a verdict
    assert rows[('e2e.json', 'global_demo')].split()[2:] == ['(not', 'run)', '-']
    assert not [k for k in rows if k[1].startswith('global_demo.')]
    assert 'unreadable' in rows[('broken.json', '(unreadable:')]


def _dataset(*args, **kwargs):
    return subprocess.run([os.path.join(REPO, 'tools', 'dataset.sh')] + [str(a) for a in args],
                          capture_output=True, text=True, timeout=kwargs.get('timeout', 60))


def test_make_dataset_refuses_an_unknown_or_missing_preset(tmp_path):
    r = _dataset('paper_3km', tmp_path / 'd')
    assert r.returncode == 2
    assert "unknown preset 'paper_3km' (presets: ci_small demo paper_2km urban)" in r.stderr
    assert not (tmp_path / 'd').exists() and not (tmp_path / 'd.partial').exists()
    r = _dataset('')
    assert r.returncode == 2 and 'PRESET is required' in r.stderr


def test_make_passes_preset_and_out_to_the_tool():
    r = subprocess.run(['make', '-n', '-C', REPO, 'dataset', 'PRESET=ci_small', 'OUT=/tmp/x'],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert 'tools/dataset.sh "ci_small" /tmp/x' in r.stdout


def _simulator_built():
    sys.path.insert(0, os.path.join(REPO, 'src'))
    try:
        from satloc.sim import native
        native.load()
        return True
    except ImportError:
        return False


@pytest.mark.skipif(not _simulator_built() and not os.environ.get('SATLOC_STRICT_TESTS'),
                    reason='the simulator is not built (make build)')
def test_make_dataset_writes_the_drive_through_a_partial_folder_and_keeps_it(tmp_path):
    out = tmp_path / 'data' / 'ci_small'
    r = _dataset('ci_small', out, '--max-frames', '3', '--quiet', timeout=300)
    assert r.returncode == 0, r.stderr
    assert (out / 'drive.bag').is_file() and (out / 'map' / 'map.yaml').is_file()
    assert (out / 'ground_truth.tum').is_file()
    assert not (tmp_path / 'data' / 'ci_small.partial').exists()
    made = (out / 'drive.bag').stat().st_mtime_ns
    r = _dataset('ci_small', out)
    assert r.returncode == 0 and 'already holds a drive' in r.stdout
    assert (out / 'drive.bag').stat().st_mtime_ns == made
    # a folder with something else in it is not a drive and is not written over
    other = tmp_path / 'other'
    other.mkdir()
    (other / 'notes.txt').write_text('mine')
    r = _dataset('ci_small', other)
    assert r.returncode == 2 and 'holds no complete drive' in r.stderr
    assert sorted(p.name for p in other.iterdir()) == ['notes.txt']


def test_the_stereo_time_bound_applies_to_1024x768_frames_only(tmp_path):
    # issue 5 bounds the time of a 1024x768 frame; the full-size Middlebury pair has no bound
    (tmp_path / 'stereo.json').write_text(json.dumps({
        'sim': {'mr_sgbm': {'ms_median': 150.0}}, 'timing_1024x768': {'mr_sgbm_ms_median': 60.0},
        'middlebury_aloe': {'mr_sgbm': {'ms_median': 350.0}}}))
    rows = {}
    for line in bench_table.table(str(tmp_path)).splitlines()[1:]:
        parts = line.split()
        rows[parts[1]] = line
    assert rows['sim.mr_sgbm.ms_median'].rstrip().endswith('NOT MET')
    assert rows['timing_1024x768.mr_sgbm_ms_median'].rstrip().endswith('ok')
    assert rows['middlebury_aloe.mr_sgbm.ms_median'].rstrip().endswith('350')


def test_blackouts_cut_only_the_vision_messages_of_the_window(tmp_path):
    rosbag = pytest.importorskip('rosbag')
    import rospy
    from nav_msgs.msg import OccupancyGrid, Odometry
    import pf_blackouts
    src, dst = str(tmp_path / 'in.bag'), str(tmp_path / 'out.bag')
    with rosbag.Bag(src, 'w') as bag:
        bag.write('/satloc/map/road', OccupancyGrid(), rospy.Time(100))
        for k in range(50):  # 5 s at 10 Hz, from t0 = 100 s
            stamp = rospy.Time.from_sec(100.0 + 0.1 * k)
            for topic, msg in (('/satloc/vo/odometry', Odometry()), ('/satloc/topview/features', OccupancyGrid())):
                msg.header.stamp = stamp
                bag.write(topic, msg, stamp)
    pf_blackouts.cut_blackout(src, dst, 1.0, 2.0)  # drops the frames at 1.0 .. 2.9 s
    with rosbag.Bag(dst) as bag:
        kept = [(t, m.header.stamp.to_sec() - 100.0) for t, m, _ in bag.read_messages()
                if t != '/satloc/map/road']
        assert sum(1 for t, _, _ in bag.read_messages(topics=['/satloc/map/road'])) == 1
    odom = [round(s, 3) for t, s in kept if t.endswith('odometry')]
    assert odom == [round(0.1 * k, 3) for k in range(50) if not 10 <= k < 30]
    assert len(kept) == 2 * 30


def test_blackouts_judge_the_window_from_5_to_40_s_after_the_blackout():
    import pf_blackouts
    # errors of 10 m during the blackout at 20-24.6 s and up to 29.6 s, then 1 m, and 4 m at 70 s
    rows = [(0.1 * k, 10.0 if 200 <= k < 296 else (4.0 if k == 700 else 1.0)) for k in range(1000)]
    row = pf_blackouts.judge(rows, 20.0, 4.6, 3.0)
    assert row['passed'] and row['max_after_m'] == 1.0 and row['final_m'] == 1.0
    rows[400] = (40.0, 3.5)  # within 5-40 s after: fails
    row = pf_blackouts.judge(rows, 20.0, 4.6, 3.0)
    assert not row['passed'] and row['max_after_m'] == 3.5
    assert not pf_blackouts.judge(rows[:250], 20.0, 4.6, 3.0)['passed']  # no frames after it: not passed
