"""`make install` (catkin_make install) gives an install space from which the whole chain runs:
`rosrun satloc localize` on the ci_small fixture, in an environment that sees the install space
and the system's ROS only (no devel space, no source tree), localizes as it does from the devel
space."""
import json
import os
import subprocess

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
FIXTURES = os.environ.get('SATLOC_FIXTURES', os.path.join(REPO, 'build', 'ws', 'build', 'satloc_fixtures'))
BUILD = os.path.dirname(FIXTURES)  # the catkin build folder the fixtures were made in
CI_SMALL = os.path.join(FIXTURES, 'ci_small')
# The chain test's bounds for ci_small with a known start (test_localize_chain.py).
FINAL_ERROR_BOUND_M = 3.0
MAX_ERROR_BOUND_M = 5.0


def _why_not():
    if not os.path.isfile(os.path.join(BUILD, 'CMakeCache.txt')):
        return 'no catkin build folder at %s: make build' % BUILD
    if not os.path.isfile(os.path.join(CI_SMALL, 'drive.bag')):
        return 'no ci_small fixture in %s: build the tests (catkin_make tests)' % FIXTURES
    return None


def _install_prefix():
    with open(os.path.join(BUILD, 'CMakeCache.txt')) as f:
        for line in f:
            if line.startswith('CMAKE_INSTALL_PREFIX:'):
                return line.split('=', 1)[1].strip()
    raise AssertionError('no CMAKE_INSTALL_PREFIX in %s/CMakeCache.txt' % BUILD)


def _in_install_space(prefix, command, home, timeout):
    """Runs a bash command with only the system's ROS and the install space sourced."""
    script = ('[ -f /opt/ros/noetic/setup.bash ] && . /opt/ros/noetic/setup.bash; '
              '. "%s/local_setup.bash" --extend; %s' % (prefix, command))
    env = {'HOME': home, 'PATH': '/usr/local/bin:/usr/bin:/bin', 'PYENV_VERSION': 'system',
           'ROS_HOME': os.path.join(home, 'ros'), 'LANG': 'C.UTF-8'}
    return subprocess.run(['bash', '-c', script], env=env, cwd=home, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope='module')
def install_space():
    r = subprocess.run(['cmake', '--build', BUILD, '--target', 'install'], capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return _install_prefix()


@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
def test_localize_runs_from_the_install_space(install_space, tmp_path):
    prefix, out = install_space, tmp_path / 'out'
    home = tmp_path / 'home'
    home.mkdir()
    # The environment sees the install space, never the devel space or the repository.
    r = _in_install_space(prefix, 'echo "$CMAKE_PREFIX_PATH"; echo "$ROS_PACKAGE_PATH"; rospack find satloc; '
                          'python3 -c "import satloc, satloc._sim; print(satloc.__file__)"', str(home), 60)
    assert r.returncode == 0, r.stderr
    cpp, rpp, share, module = r.stdout.split('\n')[:4]
    for path in cpp.split(':') + rpp.split(':'):  # the install space, or the system's ROS
        assert path.startswith(prefix) or not path.startswith((REPO, os.path.dirname(prefix))), r.stdout
    assert share == os.path.join(prefix, 'share', 'satloc'), r.stdout
    assert module.startswith(prefix + os.sep), r.stdout
    # The whole chain, cloud_mapper included, from the installed launch files, nodes and nodelets.
    r = _in_install_space(prefix, 'rosrun satloc localize --dataset "%s" --out "%s" --init known --lockstep --quiet'
                          % (CI_SMALL, out), str(home), 600)
    log = (out / 'nodes.log').read_text()[-3000:] if (out / 'nodes.log').exists() else ''
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:] + log
    assert 'process has died' not in (out / 'nodes.log').read_text(), log
    for name in ('trajectory_pf_online.tum', 'integrity.csv', 'cloud.ply', 'overlay.png', 'metrics.json'):
        assert (out / name).is_file(), name
    pf = json.loads((out / 'metrics.json').read_text())['pf_online']
    assert pf['final_error_m'] < FINAL_ERROR_BOUND_M and pf['max_error_m'] <= MAX_ERROR_BOUND_M, pf
