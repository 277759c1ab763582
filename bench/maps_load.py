#!/usr/bin/python3
"""Map load benchmark (DESIGN §9, maps.json: load_cached_s, peak_rss_mb).

  bench/maps_load.py OUT.json --bundle VEGAS_BUNDLE [--side-m 2000] [--runs 3] [--work DIR]

Makes a SIDE x SIDE m bundle at the Vegas bundle's resolution (2 km at 0.25 m/px is
8000x8000 px) by mirroring the real Vegas tile and its road mask, then starts the
map_server node on it with an empty layer cache (the cold load, which builds the cache)
and then --runs times with that cache. A load lasts from the process start until every
latched layer has reached a subscriber; the peak memory is the node's VmHWM. The
figures are the medians of the cached runs. Other maps.json keys in OUT.json are kept.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np
import yaml

LAYERS = ('satellite', 'road', 'satellite_features', 'satellite_features_distance',
          'road_likelihood')


def mirror_to(image, side):
    """Tiles `image` with alternating flips (no seams) up to side x side px."""
    h, w = image.shape[:2]
    row = np.concatenate([image if k % 2 == 0 else image[:, ::-1] for k in range(side // w + 1)], 1)
    tall = np.concatenate([row if k % 2 == 0 else row[::-1] for k in range(side // h + 1)], 0)
    return np.ascontiguousarray(tall[:side, :side])


def make_big_bundle(src, out, side_m):
    with open(os.path.join(src, 'map.yaml')) as f:
        meta = yaml.safe_load(f)
    res = float(meta['resolution'])
    side = int(round(side_m / res))
    sat = cv2.imread(os.path.join(src, meta['satellite']), cv2.IMREAD_COLOR)
    road = cv2.imread(os.path.join(src, meta['road']), cv2.IMREAD_GRAYSCALE)
    if sat is None or road is None:
        raise OSError('cannot read the images of the bundle %s' % src)
    os.makedirs(out, exist_ok=True)
    cv2.imwrite(os.path.join(out, 'satellite.jpg'), mirror_to(sat, side), [cv2.IMWRITE_JPEG_QUALITY, 90])
    cv2.imwrite(os.path.join(out, 'road.png'), mirror_to(road, side))
    half = side * res / 2.0
    doc = {'satellite': 'satellite.jpg', 'road': 'road.png', 'road_negate': False,
           'resolution': res, 'origin': [-half, -half, 0.0], 'geo_origin': meta['geo_origin']}
    with open(os.path.join(out, 'map.yaml'), 'w') as f:
        yaml.safe_dump(doc, f)
    return side


def vm_hwm_mb(pid):
    try:
        with open('/proc/%d/status' % pid) as f:
            for line in f:
                if line.startswith('VmHWM:'):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float('nan')


def one_load(bundle, cache, env, timeout=300):
    """(seconds to all layers, peak RSS MB) of one map_server start."""
    import rospy
    from nav_msgs.msg import OccupancyGrid
    got = {}
    subs = [rospy.Subscriber('map/' + n, OccupancyGrid, lambda m, n=n: got.setdefault(n, time.time()))
            for n in LAYERS]
    start = time.time()
    node = subprocess.Popen(['rosrun', 'satloc', 'map_server', '_map:=' + bundle,
                             '_cache_dir:=' + cache], env=env, stdout=subprocess.DEVNULL)
    try:
        while len(got) < len(LAYERS):
            if node.poll() is not None:
                raise RuntimeError('map_server exited with %d' % node.returncode)
            if time.time() - start > timeout:
                raise RuntimeError('map_server gave %s only after %d s' % (sorted(got), timeout))
            time.sleep(0.02)
        return max(got.values()) - start, vm_hwm_mb(node.pid)
    finally:
        node.terminate()
        node.wait(30)
        for s in subs:
            s.unregister()


def main(argv=None):
    p = argparse.ArgumentParser(prog='maps_load', description=__doc__.splitlines()[0])
    p.add_argument('out', metavar='OUT.json')
    p.add_argument('--bundle', required=True, help='the Vegas bundle (test fixture or maps import-geotiff)')
    p.add_argument('--side-m', type=float, default=2000.0)
    p.add_argument('--runs', type=int, default=3)
    p.add_argument('--work', default=None, help='folder for the big bundle (default: a temporary one)')
    args = p.parse_args(argv)
    work = args.work or tempfile.mkdtemp(prefix='satloc-maps-load-')
    port = 11300 + os.getpid() % 500
    env = dict(os.environ, ROS_MASTER_URI='http://127.0.0.1:%d' % port)
    os.environ['ROS_MASTER_URI'] = env['ROS_MASTER_URI']
    core = subprocess.Popen(['rosmaster', '--core', '-p', str(port)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        bundle = os.path.join(work, 'big')
        side = make_big_bundle(args.bundle, bundle, args.side_m)
        cache = os.path.join(work, 'cache')
        shutil.rmtree(cache, ignore_errors=True)
        import rospy
        time.sleep(1.0)
        rospy.init_node('maps_load_bench', anonymous=True, disable_signals=True)
        cold_s, cold_mb = one_load(bundle, cache, env)
        cached = [one_load(bundle, cache, env) for _ in range(args.runs)]
    except (OSError, RuntimeError, KeyError, yaml.YAMLError) as e:
        print('maps_load: error: %s' % e, file=sys.stderr)
        return 2
    finally:
        core.terminate()
        core.wait(30)
        if args.work is None:
            shutil.rmtree(work, ignore_errors=True)
    doc = {}
    if os.path.isfile(args.out):
        with open(args.out) as f:
            doc = json.load(f)
    doc.update({'load_cached_s': round(float(np.median([c[0] for c in cached])), 3),
                'peak_rss_mb': round(float(np.median([c[1] for c in cached])), 1),
                'load_cold_s': round(cold_s, 3), 'peak_rss_cold_mb': round(cold_mb, 1),
                'load_side_px': side})
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(doc, f, indent=2, sort_keys=True)
        f.write('\n')
    print('maps_load: %d px a side: cold %.2f s / %.0f MB; cached (median of %d) %.2f s / %.0f MB'
          % (side, cold_s, cold_mb, args.runs, doc['load_cached_s'], doc['peak_rss_mb']))
    return 0


if __name__ == '__main__':
    sys.exit(main())
