"""localize with the whole chain (map_server, stereo_depth, visual_odometry, topview_builder,
pf_localizer) on the ci_small fixture, --init known and global, against its ground truth."""
import json
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
sys.path.insert(0, os.path.join(REPO, 'src'))

from satloc.tum import read_tum  # noqa: E402

FIXTURES = os.environ.get('SATLOC_FIXTURES', os.path.join(REPO, 'build', 'ws', 'build', 'satloc_fixtures'))
CI_SMALL = os.path.join(FIXTURES, 'ci_small')

# The bound for ci_small, --init known: a final error under 3 m; and under 5 m at every
# frame. Measured with the default config (lockstep, deterministic): final 1.03 m, max 1.25 m,
# ATE 0.71 m (VO alone ends 10.2 m off).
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


# Under `make test` (SATLOC_STRICT_TESTS=1) the workspace and fixtures are built: a missing piece fails.
@pytest.mark.skipif(_why_not() is not None and not os.environ.get('SATLOC_STRICT_TESTS'), reason=str(_why_not()))
@pytest.mark.parametrize('init', ['known', 'global'])
def test_whole_chain_on_ci_small(tmp_path, init):
    out = tmp_path / 'out'
    r = subprocess.run([sys.executable, os.path.join(REPO, 'scripts', 'localize'), '--dataset', CI_SMALL,
                        '--out', str(out), '--init', init, '--lockstep', '--quiet'],
                       capture_output=True, text=True, timeout=600)
    log = out / 'nodes.log'
    assert r.returncode == 0, r.stderr + (log.read_text()[-3000:] if log.exists() else '')
    for name in ('trajectory_vo.tum', 'trajectory_pf_online.tum', 'trajectory_pf_smoothed.tum', 'timing.json',
                 'run.json', 'metrics.json'):
        assert (out / name).is_file(), name
    m = json.loads((out / 'metrics.json').read_text())
    frames = len(read_tum(str(out / 'trajectory_vo.tum')).stamps)
    assert len(read_tum(str(out / 'trajectory_pf_online.tum')).stamps) == frames
    assert m['init'] == init and m['frames'] == frames
    pf = m['pf_online']
    if init == 'global':
        assert pf['converged_after_s'] is not None and pf['converged_after_s'] < CONVERGED_BOUND_S, pf
    assert pf['final_error_m'] < FINAL_ERROR_BOUND_M, pf
    assert pf['max_error_m'] < MAX_ERROR_BOUND_M, pf
    timing = json.loads((out / 'timing.json').read_text())
    assert timing['nodes']['pf_localizer']['frames'] == frames - 1
    assert timing['nodes']['pf_localizer']['ms_median'] > 0
