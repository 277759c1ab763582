"""Speed of the simulator for `make bench` (sim.json of DESIGN §9).

pairs_per_s_1024x768: median over `frames` stereo pairs of the paper_2km world with the
BumbleBee2 camera, rendering only (both cores). paper_2km_generate_s: wall time of the
whole paper_2km dataset, bag included (skipped with quick=True).
"""
import json
import os
import shutil
import tempfile
import time

import numpy as np


def run_bench(json_path, quick=False, frames=15):
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    from satloc.sim.simulate import render_pair, simulate
    world = load_world(preset='paper_2km')
    w = World(world)
    w.exposure = np.ones(len(w.poses))
    times = []
    for k in np.linspace(0, len(w.poses) - 1, frames).astype(int):
        t = time.perf_counter()
        render_pair(w, int(k))
        times.append(time.perf_counter() - t)
    result = {'pairs_per_s_1024x768': round(1.0 / float(np.median(times)), 2), 'paper_2km_generate_s': None}
    if not quick:
        out = tempfile.mkdtemp(prefix='satloc_bench_sim_')
        try:
            t = time.perf_counter()
            simulate(load_world(preset='paper_2km'), out, progress=False)
            result['paper_2km_generate_s'] = round(time.perf_counter() - t, 1)
        finally:
            shutil.rmtree(out, ignore_errors=True)
    os.makedirs(os.path.dirname(os.path.abspath(json_path)), exist_ok=True)
    with open(json_path, 'w') as f:
        json.dump(result, f, indent=1)
    return result
