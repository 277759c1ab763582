"""localize with the whole chain (map_server, stereo_depth, visual_odometry, topview_builder,
pf_localizer, cloud_mapper) on the ci_small fixture, --init known and global, against its ground
truth; and every topic of DESIGN §3 published in its frame during the --init known run."""
import json
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
sys.path.insert(0, os.path.join(REPO, 'src'))

from satloc.tum import read_tum  # noqa: E402

sys.path.insert(0, HERE)
from chain_topics import EXPECTED, EXPECTED_CHILD, EXPECTED_TF  # noqa: E402

FIXTURES = os.environ.get('SATLOC_FIXTURES', os.path.join(REPO, 'build', 'ws', 'build', 'satloc_fixtures'))
CI_SMALL = os.path.join(FIXTURES, 'ci_small')

# The bound for ci_small, --init known: a final error under 3 m; and at most 5 m at every
# frame (pf_online.max_error_m <= 5). Measured with the default config (lockstep,
# deterministic): final 1.03 m, max 1.25 m, ATE 0.71 m (VO alone ends 10.2 m off).
FINAL_ERROR_BOUND_M = 3.0
MAX_ERROR_BOUND_M = 5.0
# --init global: measured converged after 4.8 s, then max 1.47 m and final 1.21 m.
CONVERGED_BOUND_S = 15.0


def _why_not():
    try:
        import rospy  # noqa: F401
    except ImportError as e:
        return str(e)
    if subprocess.run(['rospack', 'find', 'satloc'], capture_output=True).returncode != 0:
        return 'rospack cannot find satloc: source build/env.sh'
    if not os.path.isfile(os.path.join(CI_SMALL, 'drive.bag')):
        return 'no ci_small fixture in %s: build the tests (catkin_make tests)' % FIXTURES
    return None


def _check_run(out, m, init):
    for name in ('trajectory_vo.tum', 'trajectory_pf_online.tum', 'trajectory_pf_smoothed.tum', 'timing.json',
                 'run.json', 'metrics.json', 'cloud.ply', 'overlay.png'):
        assert (out / name).is_file(), name
    frames = len(read_tum(str(out / 'trajectory_vo.tum')).stamps)
    assert len(read_tum(str(out / 'trajectory_pf_online.tum')).stamps) == frames
    # integrity.csv: a row per online estimate, at its stamps, and its figures in metrics.json.
    rows = (out / 'integrity.csv').read_text().splitlines()
    assert rows[0] == 'stamp,lost,radius95_m,radius99_m' and len(rows) == frames + 1
    online = read_tum(str(out / 'trajectory_pf_online.tum')).stamps
    assert [float(r.split(',')[0]) for r in rows[1:]] == pytest.approx(list(online), abs=1e-6)
    assert m['init'] == init and m['frames'] == frames
    pf = m['pf_online']
    if init == 'global':
        assert pf['converged_after_s'] is not None and pf['converged_after_s'] < CONVERGED_BOUND_S, pf
    assert pf['final_error_m'] < FINAL_ERROR_BOUND_M, pf
    assert pf['max_error_m'] <= MAX_ERROR_BOUND_M, pf
    assert pf['radius95_median_m'] is not None and pf['radius99_exceed_pct'] <= pf['radius95_exceed_pct'], pf
    assert pf['silent_wrong_s'] == 0.0, pf  # never 10 m off on ci_small
    timing = json.loads((out / 'timing.json').read_text())
    assert timing['nodes']['pf_localizer']['frames'] == frames - 1
    assert timing['nodes']['pf_localizer']['ms_median'] > 0


# Under `make test` (SATLOC_STRICT_TESTS=1) the workspace and fixtures are built: a missing piece fails.
@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_whole_chain_on_ci_small_known_init(known_chain_run):
    """The session's shared run (conftest.py): --init known, lockstep."""
    run = known_chain_run
    assert run.returncode == 0, run.log_tail()
    _check_run(run.out, json.loads((run.out / 'metrics.json').read_text()), 'known')


@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_every_published_topic_of_the_chain_comes_in_its_frame(known_chain_run):
    """DESIGN §3: every topic that the six nodes publish (services aside) came at least once
    during the shared run, with its frame: stereo/* in the left optical frame, topview/* in
    base_link, map/* and pf/* in map, vo/odometry in odom with child base_link; and tf carried
    map -> odom (pf_localizer) and odom -> base_link (visual_odometry)."""
    assert known_chain_run.returncode == 0, known_chain_run.log_tail()
    report = known_chain_run.topics
    assert 'error' not in report, report
    seen = report['topics']
    assert not report['missing'], 'never published: %s' % ', '.join(report['missing'])
    assert sorted(seen) == sorted(EXPECTED)
    wrong = {topic: seen[topic]['frame_id'] for topic, (_, frame) in EXPECTED.items()
             if frame is not None and seen[topic]['frame_id'] != frame}
    assert not wrong, 'wrong frame_id (topic: got): %s' % wrong
    for topic, child in EXPECTED_CHILD.items():
        assert seen[topic]['child_frame_id'] == child, (topic, seen[topic])
    for parent, child in EXPECTED_TF:
        assert '%s -> %s' % (parent, child) in report['tf'], 'tf %s -> %s never came: %s' % (
            parent, child, sorted(report['tf']))


@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_whole_chain_on_ci_small_global_init(tmp_path):
    out = tmp_path / 'out'
    r = subprocess.run([sys.executable, os.path.join(REPO, 'scripts', 'localize'), '--dataset', CI_SMALL,
                        '--out', str(out), '--init', 'global', '--lockstep', '--quiet'],
                       capture_output=True, text=True, timeout=600)
    log = out / 'nodes.log'
    assert r.returncode == 0, r.stderr + (log.read_text()[-3000:] if log.exists() else '')
    _check_run(out, json.loads((out / 'metrics.json').read_text()), 'global')


def _localize(out, *extra):
    return [sys.executable, os.path.join(REPO, 'scripts', 'localize'), '--dataset', CI_SMALL, '--out', str(out),
            '--init', 'known'] + list(extra)


def _lines(path):
    return len(read_tum(str(path)).stamps)


def _drive_frames():
    """The frames of the ci_small drive (one ground-truth pose each): the simulator decides how
    many, from the route's speed profile, so the tests read it instead of fixing it."""
    return _lines(os.path.join(CI_SMALL, 'ground_truth.tum'))


@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_rate_1_keeps_the_bags_time_line_and_rate_20_drops_frames(tmp_path):
    """--rate 1 on ci_small (20 s at 512x384) takes the drive's 20 s and drops nothing (the chain
    needs about 70 ms of the 100 ms per frame); --rate 20 gives it 5 ms per frame, so it drops
    frames, and the files hold exactly the frames that were not dropped. (How many it drops
    depends on the machine and on how much of the queues it drains after the bag ends: 19 of
    207 on an idle 2-core machine, more under load; the test asks for some, not a count.)"""
    drive_s = read_tum(os.path.join(CI_SMALL, 'ground_truth.tum'))
    drive_s = drive_s.stamps[-1] - drive_s.stamps[0]
    out = tmp_path / 'rate1'
    r = subprocess.run(_localize(out, '--rate', '1', '--quiet'), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    timing = json.loads((out / 'timing.json').read_text())
    frames = _drive_frames()
    assert timing['frames'] == frames and timing['dropped_frames'] == 0, timing['dropped_by_stage']
    # paced by the bag's stamps: never faster than the drive, and at most 3 s to drain
    assert drive_s <= timing['wall_s'] <= drive_s + 3.0, timing['wall_s']
    assert json.loads((out / 'run.json').read_text())['mode'] == 'rate'
    assert json.loads((out / 'metrics.json').read_text())['runtime']['dropped_frames'] == 0

    out = tmp_path / 'rate20'
    r = subprocess.run(_localize(out, '--rate', '20', '--quiet'), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    timing = json.loads((out / 'timing.json').read_text())
    dropped = timing['dropped_by_stage']
    assert timing['frames'] == frames and 1 <= timing['dropped_frames'] < frames - 1, dropped
    assert timing['wall_s'] < drive_s / 4
    assert _lines(out / 'trajectory_pf_online.tum') == frames - timing['dropped_frames']
    assert _lines(out / 'trajectory_vo.tum') == frames - dropped['vo/odometry']
    assert json.loads((out / 'metrics.json').read_text())['runtime']['dropped_frames'] == timing['dropped_frames']


@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_sigterm_leaves_valid_partial_results(tmp_path):
    """SIGTERM after about 60 frames: exit 130, and every file is whole and agrees on the frames."""
    import re
    import signal
    import time
    out = tmp_path / 'out'
    run = subprocess.Popen(_localize(out, '--lockstep'), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    frames = _drive_frames()
    seen, deadline = '', time.time() + 300
    while time.time() < deadline:
        chunk = run.stderr.read(64)
        seen += chunk
        done = re.findall(r'(\d+)/%d \[' % frames, seen[-300:])
        if (done and int(done[-1]) >= 60) or not chunk:
            break
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=120)
    assert run.returncode == 130, seen[-2000:] + err
    assert 'interrupted after' in err and 'partial results in' in err
    info = json.loads((out / 'run.json').read_text())
    assert info['interrupted'] is True and info['frames_in_bag'] == frames
    played = info['frames_played']
    assert 60 <= played < frames
    timing = json.loads((out / 'timing.json').read_text())
    assert timing['frames'] == played and timing['dropped_frames'] == 0
    assert _lines(out / 'trajectory_vo.tum') == played
    assert _lines(out / 'trajectory_pf_online.tum') == played
    assert _lines(out / 'trajectory_pf_smoothed.tum') == played
    m = json.loads((out / 'metrics.json').read_text())  # evaluated on the frames done ('frames' is the truth's)
    assert m['pf_online']['ate_rmse_m'] >= 0 and m['vo']['final_error_m'] >= 0
    assert not [p.name for p in out.iterdir() if p.name.startswith('.tmp_')]


@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_lockstep_gives_the_same_trajectories_with_one_or_three_frames_in_flight_and_without_mapper(tmp_path):
    """--window 3 (the default) overlaps frames in the pipeline; every node still sees every
    frame in order, so the trajectories are byte for byte those of --window 1. Nothing of the
    localization reads cloud_mapper, so --no-mapper (the worlds sweep) gives them too, and so
    does recording the filter's inputs beside it (--record-pf-inputs, as the sweep does)."""
    runs = {'w1': ['--window', '1'], 'w3': ['--window', '3'], 'no_mapper': ['--no-mapper', '--record-pf-inputs']}
    for key, extra in runs.items():
        r = subprocess.run(_localize(tmp_path / key, '--lockstep', '--quiet', *extra),
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / 'w1' / 'run.json').read_text())['window'] == 1
    assert json.loads((tmp_path / 'w3' / 'run.json').read_text())['window'] == 3
    assert 'cloud_mapper' in json.loads((tmp_path / 'w3' / 'run.json').read_text())['nodes']
    assert 'cloud_mapper' not in json.loads((tmp_path / 'no_mapper' / 'run.json').read_text())['nodes']
    assert (tmp_path / 'w3' / 'cloud.ply').is_file() and not (tmp_path / 'no_mapper' / 'cloud.ply').exists()
    for name in ('trajectory_vo.tum', 'trajectory_pf_online.tum', 'trajectory_pf_smoothed.tum'):
        reference = (tmp_path / 'w1' / name).read_text()
        for key in ('w3', 'no_mapper'):
            assert (tmp_path / key / name).read_text() == reference, (key, name)


@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_recorded_pf_inputs_hold_every_frame_and_replay_the_filter(tmp_path):
    """localize --record-pf-inputs closes OUT/pf_inputs.bag with every frame's vo/odometry and
    top view and the map layers once; bench/pf_replay.py runs the filter alone on it and gives
    the node's trajectory and integrity.csv byte for byte (the same core on the same inputs in
    the same order), so a replay judges a change of the filter as the whole chain would."""
    import rosbag
    out = tmp_path / 'run'
    r = subprocess.run(_localize(out, '--lockstep', '--quiet', '--no-mapper', '--record-pf-inputs'),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and 'pf_inputs.bag' not in r.stderr, r.stderr
    assert not (out / 'pf_inputs.bag.active').exists()
    frames = len(read_tum(str(out / 'trajectory_vo.tum')).stamps)
    with rosbag.Bag(str(out / 'pf_inputs.bag')) as bag:
        counts = {t: i.message_count for t, i in bag.get_type_and_topic_info().topics.items()}
    assert counts['vo/odometry'] == frames and counts['topview/features'] == frames, counts
    for layer in ('map/road_likelihood', 'map/satellite_features_distance', 'map/road'):
        assert counts[layer] == 1, counts
    replay = tmp_path / 'replay'
    r = subprocess.run([sys.executable, os.path.join(REPO, 'bench', 'pf_replay.py'), '--inputs',
                        str(out / 'pf_inputs.bag'), '--dataset', CI_SMALL, '--out', str(replay)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for name in ('trajectory_pf_online.tum', 'integrity.csv'):
        assert (replay / name).read_text() == (out / name).read_text(), name



@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_duration_plays_only_the_first_seconds_of_the_drive(tmp_path):
    """--duration 5 plays the frames of the first 5 s (ci_small at 10 Hz: 51, stamps 0 to 5 s),
    says so in run.json, and evaluate judges those frames."""
    out = tmp_path / 'run'
    r = subprocess.run(_localize(out, '--lockstep', '--quiet', '--no-mapper', '--duration', '5'),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    truth = read_tum(os.path.join(CI_SMALL, 'ground_truth.tum'))
    for name in ('trajectory_vo.tum', 'trajectory_pf_online.tum'):
        stamps = read_tum(str(out / name)).stamps
        assert len(stamps) == int(sum(truth.stamps - truth.stamps[0] <= 5.0 + 1e-6)), name
        assert stamps[-1] - stamps[0] == pytest.approx(5.0, abs=0.11)
    run = json.loads((out / 'run.json').read_text())
    assert run['duration_s'] == 5.0 and not run['interrupted']
    assert json.loads((out / 'metrics.json').read_text())['pf_online']['ate_rmse_m'] >= 0



@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_ci_smalls_disparity_range_reaches_its_nearest_ground(known_chain_run):
    """stereo_depth checks, from tf base_link -> the left camera, that num_disparities reaches the
    nearest ground the camera sees (test_stereo_depth.py has a rig where it does not): ci_small's
    BumbleBee2-like rig does, and the shared run says nothing."""
    assert 'set ~num_disparities to' not in (known_chain_run.out / 'nodes.log').read_text()
