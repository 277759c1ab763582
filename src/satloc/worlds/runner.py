"""One world of a sweep: simulate it, localize it (--init known, and --init global on every
GLOBAL_EVERY-th world), judge the runs and write its result JSON (satloc.worlds.sweep).

A job is a plain dict (it travels to Dask workers); run_world(job) does the work through
`run_cmd(cmd, log_path, timeout_s)`, which runs a command and returns its exit status: the
sweep passes run_command (a subprocess), the tests a fake that writes the files the real
commands would. The result goes to job['result'] atomically, and only when the world is
finished, so an interrupted sweep leaves no half result and a re-run picks the world up
again. A finished dataset (DATASET/.done and its drive.bag) and a finished localize run
(OUT/.done and metrics.json) of the same world YAML and commit are kept and reused; a dataset
made anew drops the runs of the old one. Once a world is judged
its drive.bag and gt_disparity/ are removed unless job['keep_bags'] (disk: a full-size drive
is 4.7 MB a frame).

Each localize starts its own master on a free port (satloc.localize.run); the commands get
an environment without ROS_MASTER_URI and SATLOC_LOCALIZE_PORT, so that no two runs of a
sweep can share a master, whatever the caller's shell had set.
"""
import json
import os
import shutil
import signal
import subprocess
import time

from satloc.worlds import judge

GLOBAL_EVERY = 3
# A global start is judged on the first GLOBAL_WINDOW_S of its drive: converged within 60 s and
# held to the window's end (the known start judges the long haul). A global run that has not
# converged keeps 50,000 particles, so a whole 5 km drive cost it 4-9 min of the sweep.
GLOBAL_WINDOW_S = 180.0
INTERRUPTED = (130, -signal.SIGINT, -signal.SIGTERM)


class Interrupted(Exception):
    """A command of the world was interrupted (Ctrl-C, SIGTERM): no result is written."""


def repo_root():
    return os.path.abspath(os.path.join(os.path.dirname(os.path.realpath(__file__)), os.pardir, os.pardir,
                                        os.pardir))


def command_env():
    env = dict(os.environ)
    for key in ('ROS_MASTER_URI', 'SATLOC_LOCALIZE_PORT'):
        env.pop(key, None)
    src = os.path.join(repo_root(), 'src')
    env['PYTHONPATH'] = src + (os.pathsep + env['PYTHONPATH'] if env.get('PYTHONPATH') else '')
    return env


def run_command(cmd, log_path, timeout_s):
    """Runs cmd with its output in log_path; on a timeout it is sent SIGTERM (localize then
    stops its roslaunch and writes what it has), and SIGKILL 60 s later. Returns the status.
    The command gets SIGTERM too if the process that started it dies (a Dask worker closed
    by its nanny), so no simulate or localize outlives its sweep."""
    if shutil.which('setpriv'):
        cmd = ['setpriv', '--pdeathsig', 'TERM', '--'] + list(cmd)
    with open(log_path, 'w', encoding='utf-8') as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=command_env())
        try:
            return proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.terminate()
            try:
                proc.wait(60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            log.write('\nworlds: timed out after %.0f s\n' % timeout_s)
            return 124
        except BaseException:
            proc.terminate()
            proc.wait()
            raise


def simulate_cmd(job):
    return ['/usr/bin/python3', os.path.join(repo_root(), 'scripts', 'simulate'), '--quiet',
            '--world', job['world'], '--out', job['dataset'] + '.partial']


def localize_cmd(job, init):
    # The sweep judges the localization only: without cloud_mapper (which nothing of it reads)
    # the trajectories are the same in lockstep, and a world saves its CPU and a cloud.ply of
    # hundreds of MB to a few GB. The filter's inputs are kept (pf_inputs.bag): a change of the
    # filter alone is then judged on every world by replaying them (satloc.worlds.replay).
    return ['/usr/bin/python3', os.path.join(repo_root(), 'scripts', 'localize'), '--dataset', job['dataset'],
            '--out', run_dir(job, init), '--init', init, '--lockstep', '--no-mapper', '--record-pf-inputs',
            '--quiet'] + (['--duration', '%g' % GLOBAL_WINDOW_S] if init == 'global' else []) + (
                ['--config', job['config']] if job.get('config') else [])


def run_dir(job, init):
    return os.path.join(job['runs'], init)


def _log_tail(path, chars=600):
    try:
        with open(path, encoding='utf-8', errors='replace') as f:
            text = f.read()
    except OSError:
        return ''
    lines = [x for x in text.strip().splitlines() if x.strip()]
    return ' | '.join(lines[-3:])[-chars:]


def _read_json(path):
    try:
        with open(path, encoding='utf-8') as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def _stamp(job):
    """What a finished dataset or run was made from: the world YAML and the commit."""
    return 'made from %s (sha256 %s) by commit %s\n' % (job['world'], job.get('world_sha256'), job.get('code'))


def _run_stamp(job):
    """What a finished run was made from: its dataset's stamp and the localize --config."""
    return _stamp(job) + ('with --config sha256 %s\n' % job['config_sha256'] if job.get('config_sha256') else '')


def _read_text(path):
    try:
        with open(path, encoding='utf-8') as f:
            return f.read()
    except OSError:
        return None


def ensure_dataset(job, run_cmd):
    """Simulates the world unless a finished dataset is there; returns an error text or None."""
    done = os.path.join(job['dataset'], '.done')
    stamp = _stamp(job)
    if _read_text(done) == stamp and os.path.isfile(os.path.join(job['dataset'], 'drive.bag')):
        return None
    # Runs on an older dataset are not this one's.
    shutil.rmtree(job['runs'], ignore_errors=True)
    os.makedirs(job['logs'], exist_ok=True)
    partial = job['dataset'] + '.partial'
    shutil.rmtree(partial, ignore_errors=True)
    os.makedirs(os.path.dirname(partial), exist_ok=True)
    log = os.path.join(job['logs'], 'simulate.log')
    status = run_cmd(simulate_cmd(job), log, job.get('simulate_timeout_s', 7200))
    if status in INTERRUPTED:
        raise Interrupted('simulate of %s interrupted' % job['name'])
    if status != 0:
        return 'simulate failed (exit %d): %s' % (status, _log_tail(log))
    shutil.rmtree(job['dataset'], ignore_errors=True)
    os.replace(partial, job['dataset'])
    with open(done, 'w', encoding='utf-8') as f:
        f.write(stamp)
    return None


def ensure_run(job, init, run_cmd):
    """Localizes the dataset with init unless a finished run is there; returns (metrics or None,
    error text or None)."""
    out = run_dir(job, init)
    done = os.path.join(out, '.done')
    metrics = _read_json(os.path.join(out, 'metrics.json'))
    if _read_text(done) == _run_stamp(job) and metrics is not None:
        return metrics, None
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out, exist_ok=True)
    log = os.path.join(job['logs'], 'localize_%s.log' % init)
    status = run_cmd(localize_cmd(job, init), log, job.get('localize_timeout_s', 7200))
    if status in INTERRUPTED:
        raise Interrupted('localize --init %s of %s interrupted' % (init, job['name']))
    metrics = _read_json(os.path.join(out, 'metrics.json'))
    if status != 0:
        return metrics, 'localize --init %s failed (exit %d): %s' % (init, status, _log_tail(log))
    with open(done, 'w', encoding='utf-8') as f:
        f.write(_run_stamp(job))
    return metrics, None


def drive_stats(dataset):
    """DATASET/drive_stats.json, else satloc.sim.feasibility's figures of its ground truth, else
    None (never made up)."""
    stats = _read_json(os.path.join(dataset, 'drive_stats.json'))
    if stats is None:
        try:
            from satloc.sim.feasibility import ground_truth_stats
        except ImportError:
            return None
        try:
            stats = ground_truth_stats(dataset)
        except (OSError, ValueError):
            return None
    return stats


def judge_run(job, init, gt):
    from satloc.tum import TumError, read_tum
    path = os.path.join(run_dir(job, init), 'trajectory_pf_online.tum')
    try:
        return judge.run_figures(gt, read_tum(path), init), None
    except (OSError, TumError, ValueError) as e:
        return judge.failed_run(), '%s: %s' % (path, e)


def run_world(job, run_cmd=run_command):
    """Simulates, localizes and judges one world; writes and returns its result dict."""
    from satloc.tum import TumError, atomic_write_text, read_tum
    for key in ('logs', 'runs'):
        os.makedirs(job[key], exist_ok=True)
    inits = ['known'] + (['global'] if job['global'] else [])
    start = time.time()
    result = {'name': job['name'], 'index': job['index'], 'seed': job['seed'], 'small': job['small'],
              'world_sha256': job.get('world_sha256'), 'code': job.get('code'),
              'config': job.get('config'), 'config_sha256': job.get('config_sha256'),
              'params': job['params'], 'world': job['world'], 'dataset': job['dataset'], 'frames': None,
              'distance_m': None, 'max_yaw_rate_deg_s': None, 'max_lateral_acc_mps2': None,
              'vo_t_err_pct': None, 'known': judge.failed_run(),
              'global': judge.failed_run() if job['global'] else None, 'metrics': {}, 'error': None,
              'problems': [], 'timing_s': {}, 'integrity': {}}
    result['error'] = ensure_dataset(job, run_cmd)
    result['timing_s']['simulate'] = time.time() - start
    if result['error'] is None:
        try:
            gt = read_tum(os.path.join(job['dataset'], 'ground_truth.tum'))
        except (OSError, TumError) as e:
            gt, result['error'] = None, 'the dataset has no readable ground truth: %s' % e
    if result['error'] is None:
        result['frames'], result['distance_m'] = len(gt), float(gt.distances()[-1])
        stats = drive_stats(job['dataset']) or {}
        result['max_yaw_rate_deg_s'] = stats.get('max_yaw_rate_deg_s')
        result['max_lateral_acc_mps2'] = stats.get('max_lateral_acc_mps2')
        if not stats:
            result['problems'].append('no drive_stats.json and no satloc.sim.feasibility')
        for init in inits:
            t0 = time.time()
            metrics, problem = ensure_run(job, init, run_cmd)
            result['timing_s'][init] = time.time() - t0
            result['metrics'][init] = metrics
            result[init], judged = judge_run(job, init, gt)
            result['problems'] += [x for x in (problem, judged) if x]
            result['integrity'][init] = judge.integrity_of(metrics)
        vo = (result['metrics'].get('known') or {}).get('vo') or {}
        result['vo_t_err_pct'] = vo.get('kitti_t_err_pct')
    result['timing_s']['total'] = time.time() - start
    atomic_write_text(job['result'], json.dumps(result, indent=1) + '\n')
    if not job.get('keep_bags'):
        drop_images(job['dataset'])
    return result


def drop_images(dataset):
    """Removes a judged world's drive.bag and gt_disparity/ (a 5 km drive at 20 Hz in 1024x768 is
    tens of GB; the world YAML makes them again); the ground truth, map and stats stay."""
    bag = os.path.join(dataset, 'drive.bag')
    if os.path.isfile(bag):
        os.remove(bag)
    shutil.rmtree(os.path.join(dataset, 'gt_disparity'), ignore_errors=True)


def make_job(index, seed, small, world, data_dir, results_dir, params, **extra):
    name = os.path.splitext(os.path.basename(world))[0]
    job = {'name': name, 'index': index, 'seed': seed, 'small': small, 'world': os.path.abspath(world),
           'params': params, 'global': index % GLOBAL_EVERY == 0,
           'dataset': os.path.abspath(os.path.join(data_dir, name)),
           'result': os.path.abspath(os.path.join(results_dir, name + '.json')),
           'runs': os.path.abspath(os.path.join(results_dir, 'runs', name)),
           'logs': os.path.abspath(os.path.join(results_dir, 'runs', name, 'logs'))}
    job.update(extra)
    return job

