"""Speed of the simulator for `make bench` (sim.json of DESIGN §9).

pairs_per_s_1024x768: rendering only (both views, both cores) of `frames` stereo pairs
spread along the paper_2km drive with the BumbleBee2 camera; the rate of a run is one
over the median time per pair, and the figure is the median over `runs` runs.
paper_2km_generate_s: wall time of the whole paper_2km dataset, bag included, median
over `generate_runs` generations (none with quick=True).

The machine is shared, so a second file (`*_detail.json` beside the first) records the
conditions: the load average before and after, the CPU seconds per pair (which does not
depend on how many cores the benchmark got) with the rate it gives on free cores, and for
each generation its frames per second and CPU seconds (user and system, the writer
process included).
"""
import json
import os
import resource
import shutil
import tempfile
import time

import numpy as np


def _render_rate(world, frames):
    """(pairs/s from the median wall time per pair, median CPU seconds per pair)."""
    from satloc.sim.builder import World
    from satloc.sim.simulate import render_pair
    w = World(world)
    w.exposure = np.ones(len(w.poses))
    wall, cpu = [], []
    for k in np.linspace(0, len(w.poses) - 1, frames).astype(int):
        t, c = time.perf_counter(), time.process_time()
        render_pair(w, int(k))
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return 1.0 / float(np.median(wall)), float(np.median(cpu))


def _generate(world, keep):
    """Wall time (s) of one paper_2km dataset and its summary; written to `keep` if given."""
    from satloc.sim.simulate import simulate
    out = keep or tempfile.mkdtemp(prefix='satloc_bench_sim_')
    if keep and os.path.isdir(keep):
        shutil.rmtree(keep)
    try:
        t = time.perf_counter()
        c0 = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        summary = simulate(world, out, progress=False)
        wall = time.perf_counter() - t
        c1 = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        # CPU seconds of this process and of the writer process (a child that has ended).
        summary['cpu_user_s'] = sum(b.ru_utime - a.ru_utime for a, b in zip(c0, c1))
        summary['cpu_sys_s'] = sum(b.ru_stime - a.ru_stime for a, b in zip(c0, c1))
        return wall, summary
    finally:
        if not keep:
            shutil.rmtree(out, ignore_errors=True)


def run_bench(json_path, quick=False, frames=15, runs=3, generate_runs=1, keep=None):
    """Writes sim.json and sim_detail.json; returns the sim.json dict.

    `keep`: a folder where the (last) paper_2km dataset is left, for inspection.
    """
    from satloc.sim.config import load_world
    world = load_world(preset='paper_2km')
    load_before = os.getloadavg()
    rates, cpus = zip(*[_render_rate(world, frames) for _ in range(max(1, runs))])
    result = {'pairs_per_s_1024x768': round(float(np.median(rates)), 2), 'paper_2km_generate_s': None}
    generated = []
    if not quick:
        for _ in range(max(1, generate_runs)):
            wall, summary = _generate(load_world(preset='paper_2km'), keep)
            generated.append({'wall_s': round(wall, 1), 'frames': summary['frames'],
                              'distance_m': round(summary['distance_m'], 1),
                              'frames_per_s': round(summary['frames'] / wall, 2),
                              'render_pairs_per_s': round(summary['pairs_per_s'], 2),
                              'world_s': round(summary['world_s'], 1), 'satellite_s': round(summary['satellite_s'], 1),
                              'cpu_user_s': round(summary['cpu_user_s'], 1),
                              'cpu_sys_s': round(summary['cpu_sys_s'], 1)})
        result['paper_2km_generate_s'] = round(float(np.median([g['wall_s'] for g in generated])), 1)
    detail = {'date_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()), 'cpus': os.cpu_count(),
              'load_avg_1_5_15_before': [round(v, 2) for v in load_before],
              'load_avg_1_5_15_after': [round(v, 2) for v in os.getloadavg()],
              'frames_per_run': frames, 'render_runs_pairs_per_s': [round(r, 2) for r in rates],
              'cpu_s_per_pair_median': round(float(np.median(cpus)), 3),
              # what the CPU time per pair gives on this machine's cores when nothing else runs
              'pairs_per_s_on_free_cores': round(os.cpu_count() / float(np.median(cpus)), 2),
              'paper_2km_generations': generated}
    os.makedirs(os.path.dirname(os.path.abspath(json_path)), exist_ok=True)
    with open(json_path, 'w') as f:
        json.dump(result, f, indent=1)
    root, ext = os.path.splitext(json_path)
    with open(root + '_detail' + (ext or '.json'), 'w') as f:
        json.dump(detail, f, indent=1)
    return result
