"""The fault suite (satloc.faults): its injectors against known answers on synthetic frames,
its judge on known logs, and make test's quick subset of the suite on the ci_small fixture
(each fault injected into a running chain at rate 1; TESTING.md lists them all)."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
sys.path.insert(0, os.path.join(REPO, 'src'))
FIXTURES = os.environ.get('SATLOC_FIXTURES', os.path.join(REPO, 'build', 'ws', 'build', 'satloc_fixtures'))

rospy = pytest.importorskip('rospy')  # the message types; no master is needed until the last test
from sensor_msgs import point_cloud2  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image  # noqa: E402

from satloc.faults import catalog, injectors as inj, runner  # noqa: E402
from satloc.playback import _PlayClock, clock_time  # noqa: E402

W, H = 16, 8


def _frame(k):
    """A stereo frame at 10 Hz whose left pixels all hold k."""
    stamp = rospy.Time(100, 0) + rospy.Duration.from_sec(0.1 * k)
    frame = {}
    for side in ('left', 'right'):
        img = Image(height=H, width=W, encoding='bgr8', step=3 * W, data=bytes([k % 256]) * (3 * W * H))
        img.header.stamp = stamp
        info = CameraInfo(width=W, height=H, K=[1.0] * 9, P=[1.0] * 12)
        info.header.stamp = stamp
        frame['stereo/%s/image_rect' % side], frame['stereo/%s/camera_info' % side] = img, info
    return stamp, frame


def _play(injector, n=10):
    return list(injector.stream(iter([_frame(k) for k in range(n)]), None))


def _ids(out):
    return [f[inj.LEFT].data[0] for _, f in out]


def test_drop_leaves_the_window_out():
    assert _ids(_play(inj.Drop(first=3, last=6))) == [0, 1, 2, 6, 7, 8, 9]


def test_duplicate_sends_each_frame_of_the_window_twice_with_its_stamp():
    out = _play(inj.Duplicate(first=2, last=4))
    assert _ids(out) == [0, 1, 2, 2, 3, 3, 4, 5, 6, 7, 8, 9]
    assert out[2][0] == out[3][0]


def test_freeze_repeats_the_images_before_the_window_under_new_stamps():
    out = _play(inj.Freeze(first=4, last=7))
    assert _ids(out) == [0, 1, 2, 3, 3, 3, 3, 7, 8, 9]
    assert [round(s.to_sec() - 100, 1) for s, _ in out] == [round(0.1 * k, 1) for k in range(10)]
    assert out[5][1][inj.LEFT].header.stamp == out[5][0]


def test_foreign_shows_the_frames_offset_later_under_the_windows_stamps():
    out = _play(inj.Foreign(3, first=2, last=4))
    assert _ids(out) == [0, 1, 5, 6, 4, 5, 6, 7, 8, 9]
    assert [round(s.to_sec() - 100, 1) for s, _ in out] == [round(0.1 * k, 1) for k in range(10)]
    assert out[2][1][inj.LEFT].header.stamp == out[2][0] and out[3][1][inj.RIGHT_INFO].header.stamp == out[3][0]
    # Near the end of the drive there is nothing to show instead: the frames go as they are.
    assert _ids(_play(inj.Foreign(5, first=7, last=9))) == list(range(10))


def _small_drive(tmp_path):
    """A 30 x 20 m map at 0.5 m/px: a bright satellite column at u = 10 and a road along row 20,
    which a 26 s drive follows east at 1 m/s."""
    from satloc.mapbundle import write_bundle
    from satloc.tum import Trajectory, write_tum, yaw_quaternions
    sat = np.full((40, 60, 3), 50, np.uint8)
    sat[:, 10] = 250
    road = np.zeros((40, 60), bool)
    road[20, :] = True
    dataset = tmp_path / 'drive'
    write_bundle(str(dataset / 'map'), sat, 0.5, (0.0, 0.0), (40.0, -74.0, 0.0), road=road)
    t = np.arange(27.0)
    xy = np.stack([2.0 + t, np.full_like(t, 9.75), np.zeros_like(t)], axis=1)  # row 20's centre: y 9.75 m
    write_tum(str(dataset / 'ground_truth.tum'), Trajectory(100.0 + t, xy, yaw_quaternions(np.zeros_like(t))))
    return dataset


def test_shifted_satellite_moves_the_image_not_the_road(tmp_path):
    from satloc.mapbundle import load_bundle
    dataset = _small_drive(tmp_path)
    b = load_bundle(inj.ShiftedSatellite(2.0, -1.0).prepare(str(dataset), str(tmp_path / 'out')))
    bright = np.where(b.satellite[10, :, 0] == 250)[0]
    assert bright.tolist() == [14]   # 2 m east at 0.5 m/px: 4 columns
    # Shifted 1 m south too: the 4 columns uncovered in the west and the 2 rows in the north hold the mean grey, 53.
    assert (b.satellite[:, :4] == 53).all() and (b.satellite[:2, :] == 53).all() and b.satellite[2, 20, 0] == 50
    assert b.road[20].all() and b.road.sum() == 60   # the road layer stays where it was


def test_road_missing_clears_the_road_near_the_middle_of_the_drive(tmp_path):
    from satloc.mapbundle import load_bundle
    dataset = _small_drive(tmp_path)
    injector = inj.RoadMissing(0.3, 0.6, radius_m=1.0)
    b = load_bundle(injector.prepare(str(dataset), str(tmp_path / 'out')))
    # Frames 8-15 of 27 (x 10-17 m, u 19.5-33.5, rounded to 20 and 34), each clearing 1 m (2 px) around it.
    gone = np.where(~b.road[20])[0]
    assert gone.tolist() == list(range(18, 37))
    assert b.road.sum() == 60 - 19 and '(19 cells)' in injector.events[0][1]


def test_reorder_swaps_pairs_so_that_stamps_go_back():
    out = _play(inj.Reorder(first=2, last=6))
    assert _ids(out) == [0, 1, 3, 2, 5, 4, 6, 7, 8, 9]


def test_desync_delays_the_right_camera_only():
    stamp, frame = _play(inj.Desync(0.03, first=0, last=1))[0]
    assert frame[inj.LEFT].header.stamp == stamp
    assert frame[inj.RIGHT].header.stamp.to_sec() == pytest.approx(stamp.to_sec() + 0.03, abs=1e-6)
    assert frame[inj.RIGHT_INFO].header.stamp == frame[inj.RIGHT].header.stamp


def test_jump_back_restamps_and_keeps_the_truth_stamp():
    j = inj.JumpBack(10.0, first=5)
    out = list(j.stream(iter([_frame(k) for k in range(8)]), None))
    assert [round(s.to_sec() - 100, 1) for s, _ in out][4:] == [0.4, -9.5, -9.4, -9.3]
    assert all(m.header.stamp == out[6][0] for m in out[6][1].values())
    assert j.truth_stamp[inj._key(out[6][0].to_sec())] == pytest.approx(100.6)


@pytest.mark.parametrize('kind, encoding, step, size', [('16UC1', '16UC1', 2 * W, 2 * W * H),
                                                         ('bgra8', 'bgra8', 4 * W, 4 * W * H),
                                                         ('garbage', 'bgr8', 3 * W, W * H)])
def test_encodings(kind, encoding, step, size):
    _, frame = _play(inj.Encoding(kind, first=0, last=1))[0]
    for t in (inj.LEFT, inj.RIGHT):
        m = frame[t]
        assert (m.encoding, m.step, len(m.data), m.width, m.height) == (encoding, step, size, W, H)


def test_resize_makes_the_right_image_three_quarters():
    _, frame = _play(inj.Resize(first=0, last=1))[0]
    r = frame[inj.RIGHT]
    assert (r.width, r.height, len(r.data)) == (12, 6, 12 * 6 * 3)
    assert (frame[inj.LEFT].width, frame[inj.RIGHT_INFO].width) == (W, W)


def test_camera_info_faults():
    _, zero = _play(inj.CameraInfo('zero', first=0, last=1))[0]
    assert list(zero[inj.RIGHT_INFO].P) == [0.0] * 12
    _, nan = _play(inj.CameraInfo('nan', first=0, last=1))[0]
    assert all(math.isnan(v) for v in nan[inj.LEFT_INFO].K) and nan[inj.LEFT_INFO].width == 0


def test_photometric_faults():
    for kind, value in (('black', 0), ('saturated', 255)):
        _, frame = _play(inj.Photometric(kind, first=0, last=1))[0]
        assert set(frame[inj.LEFT].data) == {value}


def test_bad_clouds():
    b = inj.BadCloud('nan', first=0, last=1)
    stamp, frame = list(b.stream(iter([_frame(0)]), None))[0]
    cloud = frame['stereo/points2']
    points = np.array(list(point_cloud2.read_points(cloud)))
    assert len(points) == 2000 and not np.isfinite(points).all(axis=1).any()
    assert cloud.header.stamp.to_sec() == pytest.approx(stamp.to_sec() + 0.05)
    empty = list(inj.BadCloud('empty', first=0, last=1).stream(iter([_frame(0)]), None))[0][1]['stereo/points2']
    assert empty.width * empty.height == 0


def test_play_clock_keeps_going_forward():
    c = _PlayClock()
    assert [round(c.advance(t), 2) for t in (10.0, 10.1, 10.3, 0.0, 0.1, 60.0)] == [0.0, 0.1, 0.3, 0.4, 0.5, 0.6]


def test_sim_clock_goes_on_at_the_rate_up_to_the_next_frame():
    assert clock_time(None, 5.0, 1.0, 100.0) is None  # no frame played: no time
    assert clock_time((5.0, 100.0), None, 1.0, 100.5) == 5.0  # the next frame not known yet: held
    assert clock_time((5.0, 100.0), 5.1, 1.0, 100.04) == pytest.approx(5.04)
    assert clock_time((5.0, 100.0), 5.1, 2.0, 100.04) == pytest.approx(5.08)
    assert clock_time((5.0, 100.0), 5.1, 1.0, 109.0) == 5.1  # late: at the next stamp, not beyond
    assert clock_time((5.0, 100.0), 5.1, None, 101.0) == 5.0  # lockstep: held at the last frame
    assert clock_time((5.0, 100.0), 4.0, 1.0, 101.0) == 5.0  # a next frame stamped earlier: held


class _Player:
    """What ClockPause uses of a Playback: pause() and clock.paused, logged at each frame."""

    def __init__(self):
        self.clock, self.log = type('Clock', (), {'paused': False})(), []

    def pause(self, seconds):
        self.log.append(('pause', seconds))


def _play_on(injector, player, n=10):
    for stamp, frame in injector.stream(iter([_frame(k) for k in range(n)]), player):
        player.log.append((frame[inj.LEFT].data[0], player.clock.paused))


def test_clock_pause_pauses_the_player_before_the_frame_and_keeps_every_frame():
    player = _Player()
    _play_on(inj.ClockPause(8.0, frames=True, first=3), player)
    assert player.log[3] == ('pause', 8.0) and [e for e in player.log if e[0] != 'pause'] == [
        (k, False) for k in range(10)]


def test_clock_stall_holds_the_clock_for_the_window_while_the_frames_go_on():
    player = _Player()
    _play_on(inj.ClockPause(frames=False, first=3, last=6), player)
    assert player.log == [(k, 3 <= k < 6) for k in range(10)]


LOG = '\n'.join([
    '\x1b[33m[ WARN] [1797557158.17]: visual_odometry: time jumped by 2.100 s (limit -0 / +1.000 s): resetting\x1b[0m',
    '\x1b]2;/tmp/x/drop_20/localize.launch\x07',
    'some unrelated line that says duplicate',
    '\x1b[31m[satloc/topview_builder-6] process has died [pid 4242, exit code -11, cmd x]\x1b[0m',
    '[satloc/visual_odometry-5] process has died [pid 4243, exit code -9, cmd y]',
])


def test_judge_names_messages_crashes_and_bad_estimates():
    text = runner.said(LOG)
    assert 'unrelated' not in text and 'localize.launch' not in text
    assert runner.died(text) == [('topview_builder', -11), ('visual_odometry', -9)]
    case = catalog.Case('x', 'sensors', '', None, message=r'visual_odometry: time jumped by 2\.1',
                        kills='visual_odometry')
    good = {'answered_after': 1.0, 'final_error_m': 1.0, 'max_error_after_m': 2.0, 'files': {'a.tum': 'ok'}}
    assert runner.judge(case, good, text) == ['crashed: topview_builder (exit -11)']
    case.kills = None
    assert len(runner.judge(case, good, text)) == 1  # both deaths, one line
    quiet = catalog.Case('y', 'sensors', '', None, message=r'duplicate')
    bad = dict(good, final_error_m=9.0, answered_after=0.5, files={'a.tum': 'corrupt: line 3'})
    failures = runner.judge(quiet, bad, runner.said(LOG.split('\n')[0]))
    assert len(failures) == 4, failures  # no message, 50 % answered, final error, corrupt file


def test_every_case_has_a_known_group_and_a_unique_name():
    names = [c.name for c in catalog.CASES]
    assert len(names) == len(set(names))
    assert {c.group for c in catalog.CASES} <= {'sensors', 'time', 'kidnapping', 'processes', 'maps', 'estimate'}
    assert any(c.quick for c in catalog.CASES)


def _why_not():
    if subprocess.run(['rospack', 'find', 'satloc'], capture_output=True).returncode != 0:
        return 'rospack cannot find satloc: source build/env.sh'
    if not os.path.isfile(os.path.join(FIXTURES, 'ci_small', 'drive.bag')):
        return 'no ci_small fixture in %s: build the tests (catkin_make tests)' % FIXTURES
    return None


@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_quick_fault_subset_on_a_running_chain(tmp_path):
    r = subprocess.run([sys.executable, '-m', 'satloc.faults.runner', '--quick', '--data', FIXTURES,
                        '--out', str(tmp_path)], capture_output=True, text=True, timeout=1200,
                       cwd=os.path.join(REPO, 'src'))
    results = json.loads((tmp_path / 'faults.json').read_text())
    assert r.returncode == 0, r.stdout + r.stderr
    assert sorted(x['case'] for x in results) == sorted(c.name for c in catalog.CASES if c.quick)
    assert all(x['passed'] and x['message'] for x in results), results
