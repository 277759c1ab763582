"""Generates one dataset folder (DESIGN §4) from a world description."""
import copy
import math
import os
import shutil
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import yaml

from satloc.geo import LocalCartesian
from satloc.mapbundle import write_bundle
from satloc.sim import motion_blur, output, satellite
from satloc.sim.builder import World
from satloc.sim.config import WorldError
from satloc.sim.writer import WriterProcess


def _progress(total, enabled):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
        return tqdm(total=total, unit='frame', desc='simulate', leave=False)
    except ImportError:
        return None


def resolved_world(world, geo_origin):
    """The world as written to world.yaml: every key, the seed, and the geo origin used."""
    doc = copy.deepcopy({k: v for k, v in world.items() if not k.startswith('_')})
    doc['roads']['geo_origin'] = {'lat': float(geo_origin['lat']), 'lon': float(geo_origin['lon'])}
    return doc


def render_pair(w, k, cam=None):
    """Left and right images, left depth and labels of frame k (with `cam`, another
    camera model, e.g. the wider render of --raw). The images are blurred by the motion
    over the exposure (sensor.exposure_ms); depth and labels are those of the frame's
    instant, the middle of the exposure."""
    sensor = w.world['sensor']
    cam = cam or w.world['camera']
    left_T, right_T = w.camera_poses(k)
    dyn = w.dynamic_rows(k)
    gain = 1.35 * w.exposure[k]
    ss = int(sensor['supersample'])
    seed = int(w.world['seed']) * 100003 + 2 * k
    (left, depth, label), (right, right_depth, _) = w.scene.render_pair(
        dyn, cam, left_T, right_T, gain, gain * 1.01, sensor['noise_sigma'], sensor['vignetting'],
        seed % 2**31, (seed + 1) % 2**31, ss)
    if sensor['exposure_ms'] > 0:
        left, right = motion_blur.blur_pair(w, k, cam, left, right, depth, right_depth, 1e-3 * sensor['exposure_ms'])
    return left, right, depth, label


def _write_map(w, world, out, rng):
    """The satellite image and road mask (map bundle), and the satellite patches if asked
    for; returns (satellite image, misregistration)."""
    sat, road, _, mis = satellite.render_satellite(w, rng)
    geo = (w.geo_origin['lat'], w.geo_origin['lon'], 0.0)
    res = float(world['satellite']['resolution_m'])
    write_bundle(os.path.join(out, 'map'), sat, res, (w.sat_origin[0], w.sat_origin[1], 0.0), geo, road=road)
    if world['satellite']['patches']:
        satellite.write_patches(os.path.join(out, 'satellite_patches'), sat, w.sat_origin, res, geo, rng)
    return sat, mis


def _rendered_frames(w, n, distorter):
    """(left, right, depth, label, render seconds) of frames 0 .. n-1. Frame k + 1 renders
    on a thread of its own while the caller hands frame k to the writers (the renderer
    releases the GIL), so the cores do not wait for the Python between two frames."""
    def render(k):
        r0 = time.perf_counter()
        if distorter is None:
            left, right, depth, label = render_pair(w, k)
        else:
            left, right, depth, label = render_pair(w, k, distorter.big)
            depth, label = distorter.crop(depth), distorter.crop(label)
            left, right = distorter.distort(left), distorter.distort(right)
        return left, right, depth, label, time.perf_counter() - r0
    with ThreadPoolExecutor(1, thread_name_prefix='satloc-sim-render') as pool:
        ahead = pool.submit(render, 0)
        for k in range(n):
            frame = ahead.result()
            if k + 1 < n:
                ahead = pool.submit(render, k + 1)
            yield frame


# Free space that simulate leaves on the output's disk (bytes): below it, the drive stops with a
# clear error instead of a bag cut off by a full disk (and other programs starved of space).
MIN_FREE_BYTES = 2 * 1024 ** 3
DISK_CHECK_EVERY = 100  # frames between checks of the free space while the drive is written


def drive_bytes(camera, frames, gt_every):
    """The dataset's size, about: two rgb8 images a frame (uncompressed) and every gt_every-th
    frame a float disparity with its label image."""
    pixels = int(camera['width']) * int(camera['height'])
    return frames * (2 * 3 * pixels + 600) + (frames // max(1, gt_every) + 1) * 5 * pixels


def check_disk(out, need, what):
    """Raises WorldError naming the folder, the need and the free space when `need` more bytes
    would leave less than MIN_FREE_BYTES."""
    free = shutil.disk_usage(out).free
    if free - need < MIN_FREE_BYTES:
        raise WorldError('%s needs about %.1f GB more in %s, but its disk has %.1f GB free (simulate keeps %.0f GB '
                         'free); free some space or write elsewhere (--out)'
                         % (what, need / 1e9, out, free / 1e9, MIN_FREE_BYTES / 1024 ** 3))


def simulate(world, out, progress=True, max_frames=None, raw=False, bag_compression='none'):
    """Writes the dataset; returns a summary dict (frames, distance, timings)."""
    t0 = time.time()
    os.makedirs(out, exist_ok=True)
    w = World(world)
    rng = np.random.default_rng(int(world['seed']) + 7)
    n = len(w.poses) if max_frames is None else min(len(w.poses), max_frames)
    from satloc.sim import route
    w.exposure = 1.0 + world['sensor']['exposure_variation'] * route.smooth_noise(rng, n, 1.0, 0.97)
    t_world = time.time() - t0
    cam = world['camera']
    gt_every = int(world['gt_disparity_every'])
    check_disk(out, drive_bytes(cam, n, gt_every) // (2 if bag_compression != 'none' else 1),
               'the drive (%d frames of %dx%d)' % (n, cam['width'], cam['height']))
    # The bag and the gt_disparity files are written by a process of their own (see
    # satloc.sim.writer); started here, its start-up overlaps the satellite render.
    writer = WriterProcess((os.path.join(out, 'drive.bag'), cam, w.mount_left, w.mount_right),
                           {'distortion': world['sensor']['raw_distortion'] if raw else None,
                            'compression': bag_compression})
    bar = None
    try:
        sat, mis = _write_map(w, world, out, rng)
        t_sat = time.time() - t0 - t_world
        distorter = output.Distorter(cam, world['sensor']['raw_distortion']) if raw else None
        gps = world['gps']
        local = LocalCartesian(w.geo_origin['lat'], w.geo_origin['lon'], 0.0)
        outage_until = -1.0
        bar = _progress(n, progress)
        render_s = 0.0
        tum = []
        for k, (left, right, depth, label, seconds) in enumerate(_rendered_frames(w, n, distorter)):
            render_s += seconds
            t = float(w.times[k])
            T = w.poses[k]
            writer.submit('write_frame', t, left, right)
            writer.submit('write_odometry', t, T, (float(w.speed[k]), 0.0, 0.0), (0.0, 0.0, float(w.yaw_rate[k])))
            tum.append(output.tum_line(t, T))
            if k % DISK_CHECK_EVERY == 0 and k > 0:  # another writer may share the disk (a sweep's workers)
                check_disk(out, 0, 'the drive, at frame %d of %d,' % (k, n))
            if k % gt_every == 0:
                writer.submit('gt_disparity', os.path.join(out, 'gt_disparity'), k, depth, label,
                              cam['fx'], cam['baseline_m'])
            if gps['enabled'] and (k % max(1, int(round(world['route']['rate_hz'] / gps['rate_hz']))) == 0):
                if t > outage_until and rng.random() < gps['outage_fraction'] * 0.05:
                    outage_until = t + rng.uniform(5, 30)
                if t > outage_until:
                    e = rng.normal(0, gps['sigma_m'], 2)
                    lat, lon, alt = local.reverse(T[0, 3] + e[0], T[1, 3] + e[1], T[2, 3])
                    writer.submit('write_fix', t, float(lat), float(lon), float(alt), float(gps['sigma_m']))
            if bar is not None:
                bar.update(1)
        writer.close()
    finally:
        writer.close(check=False)
        if bar is not None:
            bar.close()
    with open(os.path.join(out, 'ground_truth.tum'), 'w') as f:
        f.writelines(tum)
    with open(os.path.join(out, 'world.yaml'), 'w') as f:
        f.write('# Fully resolved world of this dataset (simulate --world world.yaml regenerates it).\n')
        yaml.safe_dump(resolved_world(world, w.geo_origin), f, sort_keys=False)
    # What the drive asks of a car, measured on the ground truth as written (issue 24).
    from satloc.sim import feasibility
    drive = feasibility.ground_truth_stats(out)
    feasibility.write_stats(os.path.join(out, 'drive_stats.json'), drive)
    xy = np.array([T[:2, 3] for T in w.poses[:n]])
    return {'frames': n, 'distance_m': float(np.sum(np.hypot(*np.diff(xy, axis=0).T))),
            'duration_s': float(w.times[n - 1]), 'world_s': t_world, 'satellite_s': t_sat,
            'render_s': render_s, 'pairs_per_s': n / max(render_s, 1e-9), 'total_s': time.time() - t0,
            'satellite_px': list(sat.shape[1::-1]), 'misregistration_m': float(math.hypot(*mis)),
            'statics': int(len(w.statics)), 'moving_cars': len(w.traffic.cars), 'roads': len(w.net.edges),
            'max_yaw_rate_deg_s': drive['max_yaw_rate_deg_s'], 'max_lateral_acc_mps2': drive['max_lateral_acc_mps2']}
