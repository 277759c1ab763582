"""The instrument's own regression (issue 12/24, in make test): a fixed set of four small drawn
worlds (`worlds draw --small --count 4 --seed 24`), each simulated, checked feasible on its
ground truth and localized with --init known --lockstep, through the sweep's own runner
(satloc.worlds.runner.run_world, sequentially: no Dask here).

The seed is the issue's number, fixed before the bounds were chosen; it is not to be changed
to make a world pass: a world that cannot localize is a finding (issue 13 works from them).
The bounds are loose on purpose: they catch an instrument that broke, not a filter that
could be better.
"""
import os
import shutil
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
sys.path.insert(0, os.path.join(REPO, 'src'))

SEED, COUNT = 24, 4
MAX_YAW_RATE_DEG_S = 45.0      # the car's limits (issue 24 item 1), on the ground truth over 0.5 s
MAX_LATERAL_ACC_MPS2 = 3.0
PF_MAX_ERROR_M = 10.0          # pf_online's max error after the known start's 10 s grace
VO_T_ERR_PCT = 10.0            # VO alone: the KITTI translation error of the drive
# The worlds whose pf_online misses PF_MAX_ERROR_M with today's filter although the instrument
# is sound (it simulates, is feasible, and VO follows it), each with what was measured: expected
# failures, strict, so that the day the filter passes one (issue 13) this table is updated, and
# a world that newly misses fails. Lockstep runs are deterministic, but the worlds are the
# simulator's: re-measure after a change to it. None on the code of 2026-12-24 18:05 UTC (before
# the motion blur and capture changes, world_002 missed: 11.7 m at the end of its 150 m drive).
KNOWN_PF_MISSES = {}
SHARED = os.environ.get('SATLOC_SHARED_DATA', os.path.join(REPO, '..', 'shared', 'data'))


def _why_not():
    try:
        from satloc.sim.native import load
        load()
    except ImportError as e:
        return str(e)
    if shutil.which('roslaunch') is None:
        return 'roslaunch is not on PATH (source build/env.sh)'
    r = subprocess.run(['rospack', 'find', 'satloc'], capture_output=True, text=True)
    if r.returncode != 0:
        return 'satloc is not on the ROS package path (make build; source build/env.sh)'
    if not os.path.isdir(SHARED):
        return 'shared data missing: %s' % SHARED
    return None


WHY_NOT = _why_not()
pytestmark = pytest.mark.skipif(WHY_NOT is not None and not os.environ.get('SATLOC_STRICT_TESTS'),
                                reason=str(WHY_NOT))


@pytest.fixture(scope='module')
def results():
    from satloc.worlds import runner, sweep
    # In the build tree, not pytest's rotating temporary folders: a failed world can be looked at
    # after the run. Made afresh each time, so that the datasets are the simulator's of today.
    root = os.path.join(REPO, 'build', 'test_worlds_regression')
    shutil.rmtree(root, ignore_errors=True)
    jobs = sweep.plan(SEED, COUNT, True, os.path.join(root, 'data'), os.path.join(root, 'results'), shared=SHARED,
                      keep_bags=True)
    # Known starts only: the global start has its own tests, and the time is make test's.
    return {j['name']: runner.run_world(dict(j, **{'global': False}), run_cmd=runner.run_command) for j in jobs}


NAMES = ['world_%03d' % i for i in range(COUNT)]


def _explain(r):
    p = r['params']
    return '%s (%s, %s camera, %s Hz; its runs in %s): %s %s' % (
        r['name'], p['style'], p['camera.preset'], p['route.rate_hz'], os.path.dirname(r['dataset']),
        r.get('error') or '', ' '.join(r.get('problems') or []))


@pytest.mark.parametrize('name', NAMES)
def test_the_world_simulates(results, name):
    r = results[name]
    assert r['error'] is None, _explain(r)
    assert r['frames'] > 100 and r['distance_m'] > 100.0, _explain(r)


@pytest.mark.parametrize('name', NAMES)
def test_the_drive_is_feasible(results, name):
    r = results[name]
    assert r['max_yaw_rate_deg_s'] is not None, 'no drive_stats.json: ' + _explain(r)
    assert r['max_yaw_rate_deg_s'] <= MAX_YAW_RATE_DEG_S, _explain(r)
    assert r['max_lateral_acc_mps2'] <= MAX_LATERAL_ACC_MPS2, _explain(r)


@pytest.mark.parametrize('name', NAMES)
def test_vo_follows_the_world(results, name):
    r = results[name]
    assert r['vo_t_err_pct'] is not None and r['vo_t_err_pct'] <= VO_T_ERR_PCT, (r['vo_t_err_pct'], _explain(r))


@pytest.mark.parametrize('name', NAMES)
def test_the_world_localizes_within_a_loose_bound(results, name, request):
    if name in KNOWN_PF_MISSES:
        request.applymarker(pytest.mark.xfail(strict=True, reason=KNOWN_PF_MISSES[name]))
    r = results[name]
    known = r['known']
    assert known['max_error_m'] is not None, _explain(r)
    assert known['max_error_m'] <= PF_MAX_ERROR_M, (known, _explain(r))
