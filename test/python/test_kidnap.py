"""The kidnapped-drive splice (satloc.faults.kidnap) on the ci_small fixture, and its evaluator.

The answers are known from the source drive: every kept message is the source's own, re-stamped
by exactly the left-out span; the ground truth jumps where the frames were cut by the distance
between the source's poses at the cut and at the resume; the frames stay complete stereo pairs.
"""
import json
import os

import numpy as np
import pytest

from conftest import CI_SMALL
from satloc.faults import kidnap
from satloc.tum import read_tum, write_tum

CUT_S, RESUME_S = 5.0, 12.0


@pytest.fixture(scope='module')
def spliced(tmp_path_factory):
    if not os.path.isfile(os.path.join(CI_SMALL, 'drive.bag')):
        pytest.fail('the ci_small fixture is missing (%s): run make build' % CI_SMALL)
    out = str(tmp_path_factory.mktemp('kidnap') / 'ci_small_kidnapped')
    summary = kidnap.make_kidnapped(CI_SMALL, out, CUT_S, RESUME_S)
    return out, summary


def bag_messages(path):
    import rosbag
    with rosbag.Bag(path) as bag:
        return [(topic, msg, t) for topic, msg, t in bag.read_messages()]


def test_stamps_frames_and_jump(spliced):
    out, summary = spliced
    src_gt, gt = read_tum(os.path.join(CI_SMALL, 'ground_truth.tum')), read_tum(os.path.join(out, 'ground_truth.tum'))
    n = len(src_gt.stamps)
    k1, k2 = int(round(CUT_S * 10)), int(round(RESUME_S * 10))  # ci_small runs at 10 Hz from its first stamp
    assert summary['frames_kept'] == n - (k2 - k1) == len(gt.stamps)
    # The stamps go on at the frame interval across the splice (read_tum checks they increase).
    assert np.allclose(np.diff(gt.stamps), 0.1, atol=1e-6)
    assert gt.stamps[0] == src_gt.stamps[0]
    # The poses are the source's: frames [0, k1), then [k2, n).
    assert np.array_equal(gt.positions[:k1], src_gt.positions[:k1])
    assert np.array_equal(gt.positions[k1:], src_gt.positions[k2:])
    jump = np.linalg.norm(gt.positions[k1, :2] - gt.positions[k1 - 1, :2])
    expected = np.linalg.norm(src_gt.positions[k2, :2] - src_gt.positions[k1 - 1, :2])
    assert jump == pytest.approx(expected, abs=1e-6)
    assert jump > 50.0, 'the car must land far from where it was (%.1f m)' % jump
    assert summary['jump_stamp'] == pytest.approx(gt.stamps[k1], abs=1e-6)
    assert os.path.realpath(os.path.join(out, 'map')) == os.path.realpath(os.path.join(CI_SMALL, 'map'))
    with open(os.path.join(out, kidnap.SPLICE_FILE), encoding='utf-8') as f:
        assert json.load(f)['frames_dropped'] == k2 - k1


def test_bag_messages_are_spliced_consistently(spliced):
    out, _ = spliced
    gt = read_tum(os.path.join(out, 'ground_truth.tum'))
    msgs = bag_messages(os.path.join(out, 'drive.bag'))
    by_topic = {}
    for topic, msg, t in msgs:
        by_topic.setdefault(topic, []).append((msg, t))
    assert len(by_topic['/tf_static']) == 1
    src = {topic: [m for tp, m, _ in bag_messages(os.path.join(CI_SMALL, 'drive.bag')) if tp == topic]
           for topic in ('stereo/left/image_rect', 'ground_truth/odom')}
    for topic in ('stereo/left/image_rect', 'stereo/right/image_rect', 'stereo/left/camera_info',
                  'stereo/right/camera_info', 'ground_truth/odom'):
        stamps = np.array([m.header.stamp.to_sec() for m, _ in by_topic[topic]])
        # One message per kept frame, at the ground truth's stamps, in order; bag time = header stamp.
        assert np.allclose(stamps, gt.stamps, atol=1e-6), topic
        assert all(abs(t.to_sec() - m.header.stamp.to_sec()) < 0.05 for m, t in by_topic[topic]), topic
    odom = by_topic['ground_truth/odom']
    xy = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m, _ in odom])
    assert np.allclose(xy, gt.positions[:, :2], atol=1e-5)
    # The images after the splice are the source's from the resume on, only re-stamped.
    k1, k2 = int(round(CUT_S * 10)), int(round(RESUME_S * 10))
    left = by_topic['stereo/left/image_rect']
    assert left[k1][0].data == src['stereo/left/image_rect'][k2].data
    assert left[k1 - 1][0].data == src['stereo/left/image_rect'][k1 - 1].data
    assert left[k1][0].header.frame_id == src['stereo/left/image_rect'][k2].header.frame_id


def test_bad_options_are_refused(tmp_path):
    with pytest.raises(kidnap.KidnapError, match='--cut'):
        kidnap.make_kidnapped(CI_SMALL, str(tmp_path / 'a'), 10.0, 5.0)
    with pytest.raises(kidnap.KidnapError, match='beyond the end'):
        kidnap.make_kidnapped(CI_SMALL, str(tmp_path / 'b'), 5.0, 500.0)
    with pytest.raises(kidnap.KidnapError, match='missing'):
        kidnap.make_kidnapped(str(tmp_path), str(tmp_path / 'c'), 5.0, 10.0)


def test_recovery_time_of_a_known_error_profile(spliced, tmp_path):
    """An estimate that is 0.5 m off, then 300 m off for 3.0 s after the jump, then 8 m, then
    2 m: it recovers when the error falls below 5 m for good."""
    out, summary = spliced
    gt = read_tum(os.path.join(out, 'ground_truth.tum'))
    jump = summary['jump_stamp']
    dt = gt.stamps - jump
    offset = np.where(dt < 0, 0.5, np.where(dt < 3.0, 300.0, np.where(dt < 4.0, 8.0, 2.0)))
    est = read_tum(os.path.join(out, 'ground_truth.tum'))
    est.positions[:, 0] += offset
    os.makedirs(tmp_path / 'res', exist_ok=True)
    write_tum(str(tmp_path / 'res' / 'trajectory_pf_online.tum'), est)
    r = kidnap.evaluate(out, str(tmp_path / 'res'))
    assert r['recovered_after_s'] == pytest.approx(4.0, abs=1e-6)
    assert r['max_error_before_jump_m'] == pytest.approx(0.5)
    assert r['max_error_after_jump_m'] == pytest.approx(300.0)
    assert r['max_error_after_recovery_m'] == pytest.approx(2.0)
    assert r['final_error_m'] == pytest.approx(2.0)
    assert kidnap.passed(r)[0] and not kidnap.passed(r, limit_s=3.5)[0]
    assert kidnap.main(['evaluate', '--dataset', out, '--results', str(tmp_path / 'res')]) == 0
    assert kidnap.main(['evaluate', '--dataset', out, '--results', str(tmp_path / 'res'), '--limit', '3']) == 1
    # Never back under 5 m: None.
    est.positions[-1, 0] += 10.0
    write_tum(str(tmp_path / 'res' / 'trajectory_pf_online.tum'), est)
    never = kidnap.evaluate(out, str(tmp_path / 'res'))
    assert never['recovered_after_s'] is None and not kidnap.passed(never)[0]
    with pytest.raises(kidnap.KidnapError, match='not a kidnapped dataset'):
        kidnap.evaluate(CI_SMALL, str(tmp_path / 'res'))
