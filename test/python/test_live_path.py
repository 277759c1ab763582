"""The live path of localize.launch (live:=true driver:=false): a bag of distorted image_raw
(simulate --raw) rectified by rectify.launch (image_proc) feeds the chain. The rectified left
images match the simulator's own rectified render of the same frames (the ci_small fixture),
and visual_odometry answers every frame."""
import glob
import os
import signal
import socket
import subprocess
import sys
import textwrap

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
FIXTURES = os.environ.get('SATLOC_FIXTURES', os.path.join(REPO, 'build', 'ws', 'build', 'satloc_fixtures'))
CI_SMALL = os.path.join(FIXTURES, 'ci_small')
FRAMES = 8

# Saves each rectified left image (PNG named by its stamp) and counts vo/odometry.
GRAB = textwrap.dedent('''
    import sys, time, rospy, cv2
    from cv_bridge import CvBridge
    from sensor_msgs.msg import Image
    from nav_msgs.msg import Odometry
    out, frames, timeout = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    rospy.init_node('grab', anonymous=True)
    bridge, images, odometry = CvBridge(), {}, set()
    rospy.Subscriber('/satloc/stereo/left/image_rect', Image,
                     lambda m: images.setdefault(m.header.stamp.to_nsec(), m), queue_size=20)
    rospy.Subscriber('/satloc/vo/odometry', Odometry, lambda m: odometry.add(m.header.stamp.to_nsec()),
                     queue_size=20)
    deadline = time.time() + timeout
    while time.time() < deadline and len(odometry) < frames and not rospy.is_shutdown():
        time.sleep(0.1)
    for stamp, m in images.items():
        cv2.imwrite('%s/%d.png' % (out, stamp), bridge.imgmsg_to_cv2(m, 'bgr8'))
    print('odometry %d' % len(odometry))
''')


def _why_not():
    try:
        import rosbag  # noqa: F401
        import cv_bridge  # noqa: F401
    except ImportError as e:
        return str(e)
    if subprocess.run(['rospack', 'find', 'image_proc'], capture_output=True).returncode != 0:
        return 'image_proc is not installed (tools/setup.sh)'
    if not os.path.isfile(os.path.join(CI_SMALL, 'drive.bag')):
        return 'no ci_small fixture in %s: build the tests (catkin_make tests)' % FIXTURES
    return None


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _reference_images(stamps):
    import rosbag
    from cv_bridge import CvBridge
    bridge, ref = CvBridge(), {}
    with rosbag.Bag(os.path.join(CI_SMALL, 'drive.bag')) as bag:
        for _, m, _ in bag.read_messages(topics=['stereo/left/image_rect', '/stereo/left/image_rect']):
            if m.header.stamp.to_nsec() in stamps:
                ref[m.header.stamp.to_nsec()] = bridge.imgmsg_to_cv2(m, 'bgr8').astype(float)
            if len(ref) == len(stamps):
                break
    return ref


@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_raw_bag_through_rectification_feeds_the_chain(tmp_path):
    import cv2
    raw = tmp_path / 'raw'
    sim = subprocess.run([sys.executable, os.path.join(REPO, 'scripts', 'simulate'), '--preset', 'ci_small', '--raw',
                          '--max-frames', str(FRAMES), '--out', str(raw), '--quiet'],
                         capture_output=True, text=True, timeout=600)
    assert sim.returncode == 0, sim.stderr
    port = _free_port()
    env = dict(os.environ, ROS_MASTER_URI='http://127.0.0.1:%d' % port)
    log = open(tmp_path / 'launch.log', 'w')
    # a quarter of real time, so that nothing is dropped on a busy machine
    launch = subprocess.Popen(['roslaunch', '-p', str(port), 'satloc', 'localize.launch', 'live:=true',
                               'driver:=false', 'map:=%s' % (raw / 'map'), 'bag:=%s' % (raw / 'drive.bag'),
                               'rate:=0.25', 'bag_delay:=5'], env=env, stdout=log, stderr=subprocess.STDOUT,
                              start_new_session=True)
    shots = tmp_path / 'rect'
    shots.mkdir()
    try:
        grab = subprocess.run(['/usr/bin/python3', '-c', GRAB, str(shots), str(FRAMES), '180'], env=env,
                              capture_output=True, text=True, timeout=300)
    finally:
        os.killpg(launch.pid, signal.SIGINT)
        launch.wait(60)
    assert grab.returncode == 0, grab.stderr
    assert grab.stdout.strip().splitlines()[-1] == 'odometry %d' % FRAMES, \
        grab.stdout + (tmp_path / 'launch.log').read_text()[-1500:]
    files = sorted(glob.glob(str(shots / '*.png')))
    assert len(files) == FRAMES
    stamps = [int(os.path.basename(f)[:-4]) for f in files]
    ref = _reference_images(set(stamps))
    assert sorted(ref) == stamps
    last = ref[stamps[-1]]
    for f, stamp in zip(files, stamps):
        image = cv2.imread(f).astype(float)
        same = np.abs(image - ref[stamp]).mean()
        # measured 3.5-3.8 grey levels (the renders' own noise and interpolation); the fixture's
        # frames 0.2 to 1.3 s later differ from it by 10 to 20
        assert same < 6.0, 'frame %d: rectified raw differs by %.1f from the rectified render' % (stamp, same)
        if stamp != stamps[-1]:
            assert same < np.abs(image - last).mean()
