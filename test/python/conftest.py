"""Shared fixtures of the pytest tier.

known_chain_run: one `localize --init known --lockstep` run of the whole chain on the ci_small
fixture, made once per session, with chain_topics.py watching every published topic of DESIGN
§3 on the same master. test_localize_chain.py checks its accuracy and topics, and
test_live_path.py compares the live path's trajectory with it, so the chain runs once for both.
"""
import json
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
FIXTURES = os.environ.get('SATLOC_FIXTURES', os.path.join(REPO, 'build', 'ws', 'build', 'satloc_fixtures'))
CI_SMALL = os.path.join(FIXTURES, 'ci_small')
sys.path.insert(0, os.path.join(REPO, 'src'))


class ChainRun:
    """A finished localize run: its return code, stderr, output folder and the topic report."""

    def __init__(self, returncode, stderr, out, topics):
        self.returncode, self.stderr, self.out, self.topics = returncode, stderr, out, topics

    def log_tail(self, chars=3000):
        log = self.out / 'nodes.log'
        return self.stderr + (log.read_text()[-chars:] if log.exists() else '')


@pytest.fixture(scope='session')
def known_chain_run(tmp_path_factory):
    from satloc.localize import free_port
    out = tmp_path_factory.mktemp('chain_known') / 'out'
    port = free_port()
    env = dict(os.environ, SATLOC_LOCALIZE_PORT=str(port), ROS_MASTER_URI='http://127.0.0.1:%d' % port)
    watch = subprocess.Popen(['/usr/bin/python3', os.path.join(HERE, 'chain_topics.py'), '/satloc', '660'],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        r = subprocess.run([sys.executable, os.path.join(REPO, 'scripts', 'localize'), '--dataset', CI_SMALL,
                            '--out', str(out), '--init', 'known', '--lockstep', '--quiet'],
                           env=env, capture_output=True, text=True, timeout=600)
        stdout, stderr = watch.communicate(timeout=60)
    finally:
        if watch.poll() is None:
            watch.kill()
            watch.wait()
    try:
        topics = json.loads(stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        topics = {'error': 'chain_topics.py printed no report: %s' % (stderr[-2000:] or stdout[-2000:])}
    return ChainRun(r.returncode, r.stderr, out, topics)
