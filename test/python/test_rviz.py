"""rviz/satloc.rviz shows the displays of DESIGN §7 and works headless: rviz under Xvfb
(llvmpipe) during a ci_small lockstep run with --rviz subscribes to every display's topic,
each of which has a publisher, and a screenshot is not blank."""
import os
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
import xmlrpc.client

import numpy as np
import pytest
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
sys.path.insert(0, os.path.join(REPO, 'src'))
FIXTURES = os.environ.get('SATLOC_FIXTURES', os.path.join(REPO, 'build', 'ws', 'build', 'satloc_fixtures'))
CI_SMALL = os.path.join(FIXTURES, 'ci_small')
RVIZ = os.path.join(REPO, 'rviz', 'satloc.rviz')
NS = '/satloc/'
# DESIGN §7: satellite map, road likelihood, particles, PF / VO / ground-truth paths, top view,
# merged cloud, overlay.
EXPECTED = {'map/satellite', 'map/road_likelihood', 'pf/particles', 'pf/path', 'vo/path', 'ground_truth/odom',
            'topview/grid', 'topview/image', 'map/cloud', 'map/overlay'}
PENDING = set()  # every display's topic has a publisher
IMPORT = '/usr/bin/import'  # ImageMagick (/usr/local/bin/convert is something else)


def display_topics():
    with open(RVIZ, encoding='utf-8') as f:
        displays = yaml.safe_load(f)['Visualization Manager']['Displays']
    return {d.get('Topic') or d.get('Image Topic') for d in displays if d.get('Enabled')}


def test_rviz_config_has_the_displays_of_design_7():
    assert display_topics() == EXPECTED
    with open(RVIZ, encoding='utf-8') as f:
        config = yaml.safe_load(f)['Visualization Manager']
    assert config['Global Options']['Fixed Frame'] == 'map'
    pose_tool = [t for t in config['Tools'] if t['Class'] == 'rviz/SetInitialPose']
    assert pose_tool and pose_tool[0]['Topic'] == 'initialpose'  # relative: pf_localizer's in the namespace


def _why_not():
    for tool in ('Xvfb', 'rviz', 'roslaunch'):
        if shutil.which(tool) is None:
            return '%s is not installed (tools/setup.sh)' % tool
    if not os.path.isfile(IMPORT):
        return 'ImageMagick (%s) is not installed' % IMPORT
    if not os.path.isfile(os.path.join(CI_SMALL, 'drive.bag')):
        return 'no ci_small fixture in %s: build the tests (catkin_make tests)' % FIXTURES
    return None


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _free_display():
    for n in range(90, 190):
        if not os.path.exists('/tmp/.X%d-lock' % n) and not os.path.exists('/tmp/.X11-unix/X%d' % n):
            return n
    raise RuntimeError('no free X display number')


class _Progress(threading.Thread):
    """Follows the tqdm bar on the tool's stderr: the number of frames done."""

    def __init__(self, stream):
        super().__init__(daemon=True)
        self.stream, self.frames, self.text = stream, 0, ''

    def run(self):
        for chunk in iter(lambda: self.stream.read(256), ''):
            self.text += chunk
            done = re.findall(r'(\d+)/\d+ \[', self.text[-400:])
            if done:
                self.frames = int(done[-1])


def _system_state(uri):
    code, msg, (pubs, subs, _) = xmlrpc.client.ServerProxy(uri).getSystemState('/test_rviz')
    assert code == 1, msg
    return {t: set(n) for t, n in pubs}, {t: set(n) for t, n in subs}


def _wait(condition, timeout_s, what):
    deadline = time.time() + timeout_s
    while not condition():
        assert time.time() < deadline, 'no %s within %.0f s' % (what, timeout_s)
        time.sleep(0.2)


@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_rviz_headless_on_ci_small(tmp_path):
    display, port = _free_display(), _free_port()
    xvfb = subprocess.Popen(['Xvfb', ':%d' % display, '-screen', '0', '1280x800x24', '-nolisten', 'tcp'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    out = tmp_path / 'out'
    env = dict(os.environ, DISPLAY=':%d' % display, LIBGL_ALWAYS_SOFTWARE='1', SATLOC_LOCALIZE_PORT=str(port))
    uri = 'http://127.0.0.1:%d' % port
    run = None
    try:
        _wait(lambda: os.path.exists('/tmp/.X11-unix/X%d' % display), 20, 'Xvfb')
        run = subprocess.Popen([sys.executable, os.path.join(REPO, 'scripts', 'localize'), '--dataset', CI_SMALL,
                                '--out', str(out), '--lockstep', '--rviz'], env=env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        progress = _Progress(run.stderr)
        progress.start()
        # late in the drive: the paths and particles have been drawn for a while
        _wait(lambda: progress.frames >= 150 or run.poll() is not None, 300, 'frame 150 of the run')
        assert run.poll() is None, progress.text[-2000:]
        pubs, subs = _system_state(uri)
        for topic in sorted(EXPECTED):
            name = NS + topic
            assert NS + 'rviz' in subs.get(name, set()), 'rviz does not subscribe to %s' % name
            if topic not in PENDING:
                assert pubs.get(name), 'no publisher on %s (rviz display)' % name
        shot = tmp_path / 'rviz.png'
        subprocess.run([IMPORT, '-display', ':%d' % display, '-window', 'root', str(shot)], check=True, timeout=60)
        keep = os.environ.get('SATLOC_RVIZ_SHOT')  # to look at it
        if keep:
            shutil.copy(shot, keep)
        assert run.wait(300) == 0, progress.text[-2000:]
    finally:
        if run is not None and run.poll() is None:
            run.terminate()
            run.wait(60)
        xvfb.terminate()
        xvfb.wait(20)
    import cv2
    image = cv2.imread(str(shot))
    assert image is not None and image.shape[:2] == (800, 1280)
    # not blank where rviz draws the scene (the centre, between the side docks): rviz's
    # background (48, 48, 48) covers well under 90 % of it and the map brings many colours
    scene = image[200:600, 450:900].reshape(-1, 3)
    background = np.all(scene == 48, axis=1).mean()
    assert background < 0.9, 'the scene is %.0f %% background' % (100 * background)
    assert len(np.unique(scene, axis=0)) > 50, 'only %d colours in the scene' % len(np.unique(scene, axis=0))
