"""Tests of localize (first form): option checks, frame grouping, the files it writes, and
one run end to end on a short simulated drive against its ground truth."""
import argparse
import json
import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
sys.path.insert(0, os.path.join(REPO, 'src'))

from satloc import localize  # noqa: E402
from satloc.tum import read_tum  # noqa: E402


def options(**kw):
    base = dict(dataset='.', out='out', init='known', lockstep=True, rate=None, config=None, rviz=False, quiet=True)
    base.update(kw)
    return argparse.Namespace(**base)


def stamped(sec, topic):
    return SimpleNamespace(header=SimpleNamespace(stamp=sec), topic=topic)


def test_options_name_what_is_wrong(tmp_path, monkeypatch):
    with pytest.raises(localize.LocalizeError, match='no such folder'):
        localize.check_options(options(dataset=str(tmp_path / 'missing')))
    with pytest.raises(localize.LocalizeError, match='has no drive.bag'):
        localize.check_options(options(dataset=str(tmp_path)))
    (tmp_path / 'drive.bag').write_bytes(b'')
    for bad in (0.0, -1.0, float('nan')):
        with pytest.raises(localize.LocalizeError, match='--rate .*must be a positive number'):
            localize.check_options(options(dataset=str(tmp_path), rate=bad))
    with pytest.raises(localize.LocalizeError, match='has no map/map.yaml'):
        localize.check_options(options(dataset=str(tmp_path)))
    (tmp_path / 'map').mkdir()
    (tmp_path / 'map' / 'map.yaml').write_text('resolution: 0.5\n')
    with pytest.raises(localize.LocalizeError, match='--init known: .* has no ground_truth.tum'):
        localize.check_options(options(dataset=str(tmp_path)))
    localize.check_options(options(dataset=str(tmp_path), init='global'))  # global needs no ground truth
    (tmp_path / 'ground_truth.tum').write_text('0 0 0 0 0 0 0 1\n')
    localize.check_options(options(dataset=str(tmp_path)))  # a valid set passes
    with pytest.raises(localize.LocalizeError, match='--window 0: must be at least 1 frame'):
        localize.check_options(options(dataset=str(tmp_path), window=0))
    for bad in (0.0, -5.0, float('inf')):
        with pytest.raises(localize.LocalizeError, match='--duration .*must be a positive number of seconds'):
            localize.check_options(options(dataset=str(tmp_path), duration=bad))
    localize.check_options(options(dataset=str(tmp_path), duration=60.0))
    monkeypatch.delenv('DISPLAY', raising=False)
    with pytest.raises(localize.LocalizeError, match='--rviz: no X display'):
        localize.check_options(options(dataset=str(tmp_path), rviz=True))
    monkeypatch.setenv('DISPLAY', ':99')
    localize.check_options(options(dataset=str(tmp_path), rviz=True))
    assert localize.bundle_resolution(str(tmp_path / 'map')) == 0.5
    (tmp_path / 'map' / 'map.yaml').write_text('resolution: -1\n')
    with pytest.raises(localize.LocalizeError, match='resolution must be a positive number'):
        localize.bundle_resolution(str(tmp_path / 'map'))


def test_start_pose_is_the_ground_truth_nearest_the_first_frame(tmp_path):
    gt = tmp_path / 'gt.tum'
    yaw = 0.7
    gt.write_text('10.0 1 2 0 0 0 0 1\n10.1 3 4 0 0 0 %.12f %.12f\n10.2 5 6 0 0 0 0 1\n'
                  % (np.sin(yaw / 2), np.cos(yaw / 2)))
    x, y, th = localize.start_pose(str(gt), 10.09)
    assert (x, y) == (3.0, 4.0) and th == pytest.approx(yaw)


def test_overrides_are_checked(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('pf_localiser: {particles: 10}\n')
    with pytest.raises(localize.LocalizeError, match="unknown node 'pf_localiser'"):
        localize.read_overrides(str(bad))
    bad.write_text('visual_odometry: 3\n')
    with pytest.raises(localize.LocalizeError, match='must map parameter names'):
        localize.read_overrides(str(bad))
    bad.write_text('visual_odometry: {a: [1\n')
    with pytest.raises(localize.LocalizeError, match='not valid YAML'):
        localize.read_overrides(str(bad))
    with pytest.raises(localize.LocalizeError, match='cannot read'):
        localize.read_overrides(str(tmp_path / 'none.yaml'))
    good = tmp_path / 'good.yaml'
    good.write_text('visual_odometry: {min_inliers: 20, publish_tf: false, inlier_threshold_px: 1.2}\n')
    xml = localize.launch_xml(localize.read_overrides(str(good)), '/d/map', '/o', 'global', 0.5)
    assert '<include file="$(find satloc)/launch/localize.launch">' in xml
    for arg in ('name="map" value="/d/map"', 'name="resolution" value="0.5"', 'name="init" value="global"',
                'name="output_dir" value="/o"'):
        assert '<arg %s/>' % arg in xml
    for arg in ('name="ns" value="satloc"', 'name="use_sim_time" value="false"', 'name="static_tf" value="false"',
                'name="rviz" value="false"'):
        assert '<arg %s/>' % arg in xml
    assert '<param name="/satloc/visual_odometry/min_inliers" value="20" type="int"/>' in xml
    assert '<param name="/satloc/visual_odometry/publish_tf" value="false" type="bool"/>' in xml
    assert '<param name="/satloc/visual_odometry/inlier_threshold_px" value="1.2" type="double"/>' in xml
    assert '<arg name="rviz" value="true"/>' in localize.launch_xml({}, rviz=True)
    assert '<arg name="nodelets" value="true"/>' in localize.launch_xml({})
    assert '<arg name="nodelets" value="false"/>' in localize.launch_xml({}, nodelets=False)
    assert '<arg name="mapper" value="true"/>' in localize.launch_xml({})
    assert '<arg name="mapper" value="false"/>' in localize.launch_xml({}, mapper=False)


def test_lockstep_waits_for_transforms_unless_the_user_says_otherwise():
    merged = localize.merge_overrides(localize.LOCKSTEP_PARAMS, {'cloud_mapper': {'tf_timeout': 2.0},
                                                                 'pf_localizer': {'particles': 10}})
    assert merged['topview_builder']['tf_timeout'] == localize.LOCKSTEP_PARAMS['topview_builder']['tf_timeout']
    assert merged['cloud_mapper']['tf_timeout'] == 2.0 and merged['pf_localizer'] == {'particles': 10}
    assert localize.LOCKSTEP_PARAMS['cloud_mapper']['tf_timeout'] == 30.0  # the base is not modified


def test_only_connected_inbound_links_count_as_linked():
    """getBusInfo rows as roscpp gives them: a subscriber whose link is not up yet is not linked."""
    from satloc.playback import inbound_topics
    rows = [[1, 'http://vm:40001/', 'i', 'TCPROS', '/satloc/vo/odometry', True, 'TCPROS connection on port 5'],
            [2, 'http://vm:40002/', 'i', 'TCPROS', '/satloc/topview/features', False, ''],
            [3, '/satloc/cloud_mapper', 'o', 'TCPROS', '/satloc/pf/pose', True, ''],
            [4, 'http://vm:40003/', 'i', 'TCPROS']]
    assert inbound_topics(rows) == {'/satloc/vo/odometry'}
    assert inbound_topics([]) == set()


def test_frames_are_grouped_by_stamp_and_incomplete_ones_dropped():
    msgs = []
    for sec in (3, 1, 2):
        for t in localize.STEREO_TOPICS:
            if sec == 2 and t.endswith('right/image_rect'):
                continue  # frame 2 misses its right image
            msgs.append(('/' + t if sec == 3 else t, stamped(sec, t)))
    frames = localize.group_frames(msgs)
    assert [s for s, _ in frames] == [1, 3]
    assert all(sorted(f) == sorted(localize.STEREO_TOPICS) for _, f in frames)
    assert frames[1][1]['stereo/left/camera_info'].topic == 'stereo/left/camera_info'


def test_trajectory_is_written_as_tum(tmp_path):
    odom = []
    for k in range(3):
        stamp = SimpleNamespace(to_sec=lambda k=k: 10.0 + 0.1 * k)
        pose = SimpleNamespace(position=SimpleNamespace(x=k * 1.5, y=-0.25 * k, z=0.0),
                               orientation=SimpleNamespace(x=0.0, y=0.0, z=np.sin(0.05 * k), w=np.cos(0.05 * k)))
        odom.append(SimpleNamespace(header=SimpleNamespace(stamp=stamp), pose=SimpleNamespace(pose=pose)))
    path = tmp_path / 'trajectory_vo.tum'
    localize.write_trajectory(str(path), odom)
    t = read_tum(str(path))
    np.testing.assert_allclose(t.stamps, [10.0, 10.1, 10.2])
    np.testing.assert_allclose(t.positions[:, 0], [0.0, 1.5, 3.0])
    np.testing.assert_allclose(t.positions[:, 1], [0.0, -0.25, -0.5])


def test_timing_summary():
    t = localize.timing_summary(20.0, 30.0, {'visual_odometry': [10, 30, 20, 40, 50]})
    assert t['realtime_factor'] == pytest.approx(1.5)
    assert t['dropped_frames'] == 0
    # numpy's linear percentile: 95 % of the way from the smallest to the largest of 5 = 40 + 0.8 * 10
    assert t['nodes']['visual_odometry'] == {'ms_median': 30.0, 'ms_p95': pytest.approx(48.0), 'frames': 5}
    t = localize.timing_summary(10.0, 20.0, {}, {'pf/pose': [100.0, 300.0]}, frames=7,
                                dropped={'vo/odometry': 1, 'topview/features': 2, 'pf/pose': 3})
    assert t['dropped_frames'] == 3 and t['frames'] == 7 and t['dropped_by_stage']['topview/features'] == 2
    assert t['latency']['pf/pose'] == {'ms_median': 200.0, 'ms_p95': pytest.approx(290.0), 'frames': 2}


def test_rate_schedule_and_dropped_frames():
    # a 10 Hz drive at --rate 2 is published every 0.05 s of wall time from the first frame
    np.testing.assert_allclose(localize.frame_schedule([100.0, 100.1, 100.3], 2.0, 50.0), [50.0, 50.05, 50.15])
    np.testing.assert_allclose(localize.frame_schedule([100.0, 100.1], 0.5, 0.0), [0.0, 0.2])
    answered = {'vo/odometry': lambda s: True, 'topview/features': lambda s: s % 2 == 0,
                'pf/pose': lambda s: s % 3 == 0}
    assert localize.dropped_by_stage(range(6), answered) == {'vo/odometry': 0, 'topview/features': 3, 'pf/pose': 4}


def _odom(t, x):
    pose = SimpleNamespace(position=SimpleNamespace(x=x, y=0.0, z=0.0),
                           orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0))
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(to_sec=lambda: t)),
                           pose=SimpleNamespace(pose=pose))


def test_outputs_are_written_atomically_and_say_when_interrupted(tmp_path, monkeypatch):
    args = options(out=str(tmp_path), rate=2.0)
    localize.write_outputs(args, [], [1.5], localize.timing_summary(1.0, 2.0, {}), True, 4, 10)
    run = json.loads((tmp_path / 'run.json').read_text())
    assert run['interrupted'] is True and run['mode'] == 'rate' and run['rate'] == 2.0
    assert (run['frames_played'], run['frames_in_bag']) == (4, 10)
    assert (tmp_path / 'vo_lost.txt').read_text().splitlines()[1] == '1.500000000'
    # a write that fails half-way leaves the previous file whole, and no temporary behind
    before = (tmp_path / 'trajectory_vo.tum').read_text()

    def interrupted_rename(*a, **k):
        raise KeyboardInterrupt  # Ctrl-C between writing the temporary file and renaming it
    monkeypatch.setattr(os, 'replace', interrupted_rename)
    with pytest.raises(KeyboardInterrupt):
        localize.write_outputs(args, [_odom(10.0, 1.0)], [], {}, False)
    assert (tmp_path / 'trajectory_vo.tum').read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ['run.json', 'timing.json', 'trajectory_vo.tum', 'vo_lost.txt']


def _why_no_ros():
    try:
        import rospy  # noqa: F401
        from satloc.sim import native
        native.load()
    except ImportError as e:
        return str(e)
    if subprocess.run(['rospack', 'find', 'satloc'], capture_output=True).returncode != 0:
        return 'rospack cannot find satloc: source build/env.sh'
    return None


# Under `make test` (SATLOC_STRICT_TESTS=1) the workspace is built: a missing piece fails.
@pytest.mark.skipif(_why_no_ros() is not None and not os.environ.get('SATLOC_STRICT_TESTS'),
                    reason=str(_why_no_ros()))
def test_end_to_end_on_a_short_drive(tmp_path):
    """A 40 m drive: localize writes the DESIGN §4 files and the VO ends near the truth."""
    world = tmp_path / 'world.yaml'
    preset = os.path.join(REPO, 'src', 'satloc', 'sim', 'presets', 'ci_small.yaml')
    text = open(preset).read().replace('length_m: 300', 'length_m: 40')
    assert 'length_m: 40' in text
    world.write_text(text)
    dataset, out = tmp_path / 'drive', tmp_path / 'out'
    sim = subprocess.run([sys.executable, os.path.join(REPO, 'scripts', 'simulate'), '--world', str(world),
                          '--out', str(dataset), '--quiet'], capture_output=True, text=True)
    assert sim.returncode == 0, sim.stderr
    r = subprocess.run([sys.executable, os.path.join(REPO, 'scripts', 'localize'), '--dataset', str(dataset),
                        '--out', str(out), '--lockstep', '--quiet'], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    for name in ('trajectory_vo.tum', 'vo_lost.txt', 'timing.json', 'run.json', 'metrics.json'):
        assert (out / name).is_file(), name
    m = json.loads((out / 'metrics.json').read_text())
    frames = len(read_tum(str(out / 'trajectory_vo.tum')).stamps)
    assert m['frames'] == frames and frames >= 20
    assert m['vo']['lost_frames'] == 0
    assert m['vo']['final_error_m'] < 0.03 * m['distance_m']
    timing = json.loads((out / 'timing.json').read_text())
    assert timing['nodes']['visual_odometry']['frames'] == frames - 1
    assert timing['nodes']['visual_odometry']['ms_median'] > 0
    # the CPU of the chain's processes: as nodelets, the manager does the image and cloud work
    cpu = timing['cpu']
    assert cpu['frames'] == frames
    assert cpu['processes']['nodelet_manager']['ms_per_frame'] > 0
    assert cpu['processes']['pf_localizer']['cpu_s'] > 0
    assert cpu['total_ms_per_frame'] >= max(p['ms_per_frame'] for p in cpu['processes'].values())


def test_cli_error_is_clear(tmp_path):
    r = subprocess.run([sys.executable, os.path.join(REPO, 'scripts', 'localize'), '--dataset',
                        str(tmp_path / 'nowhere'), '--out', str(tmp_path / 'o')], capture_output=True, text=True)
    assert r.returncode == 2
    assert 'localize: error: --dataset' in r.stderr and 'Traceback' not in r.stderr
