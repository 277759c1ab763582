"""Worlds drawn over the whole space of DESIGN §10 (`worlds draw`, issue 12).

Every world is drawn from (seed, index) alone, with its own generator, so world k is the
same whatever --count is (`--count 16` extends `--count 4`) and `--small` draws the very same
values: it only shortens the route and scales the camera down (the make test regression).

Each drawn value comes from RANGES or CHOICES below (the tests check every draw against
them). Two couplings keep a world one a car can drive and the simulator can build:
- the hills' amplitude is drawn in 0-15 m but never steeper than MAX_GRADE (2 pi A / lambda):
  15 m at a 200 m wavelength would be a 47 % road;
- on the real networks of the shared data the route is at most ROUTE_CAP_M of that file (the
  drawn share of the 2-5 km range applied to what fits), since small_area.osm has 386 m of
  roads in all.
"""
import math
import os

import numpy as np
import yaml

# Drawn uniformly in [low, high] (integers where INTEGER says so).
RANGES = {
    'terrain.hill_wavelength_m': (200.0, 800.0),
    'terrain.hill_amplitude_m': (0.0, 15.0),
    'markings.density': (0.02, 1.0),
    'traffic.moving_per_km': (0.0, 40.0),
    'traffic.parked_per_km': (0.0, 60.0),
    'scenery.trees_per_km': (0.0, 150.0),
    'scenery.buildings_per_km': (0.0, 60.0),
    'scenery.poles_per_km': (0.0, 50.0),
    'scenery.bushes_per_km': (0.0, 80.0),
    'satellite.resolution_m': (0.15, 0.5),
    'satellite.blur_px': (0.5, 2.5),
    'satellite.misregistration_m': (0.0, 1.5),
    'satellite.jpeg_quality': (60, 95),
    'satellite.appearance_shift': (0.0, 0.7),
    'lighting.sun_elevation_deg': (15.0, 80.0),
    'lighting.sun_azimuth_deg': (0.0, 360.0),
    'satellite.sun_elevation_deg': (20.0, 80.0),
    'satellite.sun_azimuth_deg': (0.0, 360.0),
    'satellite.changes.markings_repainted': (0.0, 0.4),
    'satellite.changes.markings_missing': (0.0, 0.4),
    'satellite.changes.patches': (0.0, 0.3),
    'satellite.changes.parked_moved': (0.0, 1.0),
    'route.speed_kph.min': (20, 90),
    'route.speed_kph.mean': (20, 90),
    'route.speed_kph.max': (20, 90),
    'route.stops': (0.0, 0.5),
    'route.length_m': (2000, 5000),
    'route.loops': (0, 2),
}
INTEGER = {'satellite.jpeg_quality', 'route.speed_kph.min', 'route.speed_kph.mean', 'route.speed_kph.max',
           'route.length_m', 'route.loops'}
# --small: a drive of 12-18 s (the drawn share of the range) at the drawn mean speed, within
# 150-300 m: the known start's 10 s grace must leave something to judge even at 90 km/h (the
# car is slower than its mean in bends and at junctions, so the drive lasts longer).
SMALL_DURATION_S = (12.0, 18.0)
SMALL_LENGTH_M = (150, 300)
SMALL_CAMERA_WIDTH = 320            # px: every preset scaled to about this width with --small,
SMALL_CAMERA_MIN_HEIGHT = 160       # but no lower than this (kitti's 1242x375 would be 97 px high)
MAX_GRADE = 0.15                    # nominal 2 pi A / lambda of the hills (the 8 m at 400 m: 12.6 %)

PROCEDURAL_STYLES = ('rural', 'village', 'urban', 'mixed')
# The real road networks of the shared data (DESIGN: ../shared/data): style -> (source, file).
FILE_STYLES = {
    'osm_west_oakland': ('osm', os.path.join('osm', 'West-Oakland.osm.bz2')),
    'osm_small_area': ('osm', os.path.join('osm', 'small_area.osm')),
    'geojson_vegas': ('geojson', os.path.join('spacenet_vegas_img0', 'AOI_2_Vegas_img0.geojson')),
}
# The longest route each real network fits (m), and the most loops (revisits) it allows, from
# simulate's route search on it (small_area.osm: 386 m of roads, no room to come back).
ROUTE_CAP_M = {'osm_west_oakland': 2000, 'osm_small_area': 160, 'geojson_vegas': 1500}
LOOPS_CAP = {'osm_small_area': 0}
CHOICES = {
    'style': PROCEDURAL_STYLES + tuple(FILE_STYLES),
    'camera.preset': ('bumblebee2', 'kitti', 'wide640', 'hd720'),
    'route.rate_hz': (10, 15, 20),
    'scenery.guard_rails': (True, False),
}
# The flat keys of a drawn world's parameters (worlds.json "params"), in drawing order.
PARAM_KEYS = ('style',) + tuple(RANGES) + ('camera.preset', 'route.rate_hz', 'scenery.guard_rails')


class DrawError(ValueError):
    """A draw that cannot be made (a bad count, a missing shared data file)."""


def shared_data_dir():
    """SATLOC_SHARED_DATA, else ../shared/data relative to the repository (as the tests)."""
    repo = os.path.join(os.path.dirname(os.path.realpath(__file__)), os.pardir, os.pardir, os.pardir)
    return os.path.abspath(os.environ.get('SATLOC_SHARED_DATA') or os.path.join(repo, os.pardir, 'shared', 'data'))


def _round(key, value):
    if key in INTEGER:
        return int(round(value))
    return round(float(value), 4 if key == 'satellite.resolution_m' else 3)


def draw_params(seed, index):
    """The flat drawn parameters {PARAM_KEYS: value} of world `index` of `seed`."""
    rng = np.random.default_rng([int(seed), int(index)])
    p = {'style': str(CHOICES['style'][int(rng.integers(len(CHOICES['style'])))])}
    for key, (low, high) in RANGES.items():
        if key in INTEGER:
            p[key] = int(rng.integers(low, high + 1))
        else:
            p[key] = _round(key, rng.uniform(low, high))
    # One uniform draw scales the amplitude below the grade limit of the drawn wavelength.
    highest = RANGES['terrain.hill_amplitude_m'][1]
    top = min(highest, MAX_GRADE * p['terrain.hill_wavelength_m'] / (2 * math.pi))
    p['terrain.hill_amplitude_m'] = round(p['terrain.hill_amplitude_m'] / highest * top, 3)
    speeds = sorted(p[k] for k in ('route.speed_kph.min', 'route.speed_kph.mean', 'route.speed_kph.max'))
    p['route.speed_kph.min'], p['route.speed_kph.mean'], p['route.speed_kph.max'] = speeds
    for key in ('camera.preset', 'route.rate_hz', 'scenery.guard_rails'):
        p[key] = CHOICES[key][int(rng.integers(len(CHOICES[key])))]
    p['seed'] = int(rng.integers(1, 2 ** 31 - 1))
    return p


def _length_share(p):
    low, high = RANGES['route.length_m']
    return (p['route.length_m'] - low) / float(high - low)


def route_length(p, small=False):
    """The route's length (m): the drawn share of the 2-5 km range, or with --small of
    SMALL_DURATION_S at the drawn mean speed (within SMALL_LENGTH_M); on a real network within
    [min(low, cap / 2), min(high, cap)] of what it fits (ROUTE_CAP_M)."""
    share = _length_share(p)
    cap = ROUTE_CAP_M.get(p['style'], math.inf)
    if small:
        low, high = SMALL_DURATION_S
        length = (low + share * (high - low)) * p['route.speed_kph.mean'] / 3.6
        length = min(max(length, SMALL_LENGTH_M[0]), SMALL_LENGTH_M[1], cap)
    else:
        low, high = RANGES['route.length_m']
        low, high = min(low, 0.5 * cap), min(high, cap)
        length = low + share * (high - low)
    return int(round(length / 10.0) * 10)


def route_loops(p, small=False):
    """The drawn loops, none with --small (a 150-300 m drive has no room to come back) and at most
    LOOPS_CAP on a real network."""
    return 0 if small else min(p['route.loops'], LOOPS_CAP.get(p['style'], p['route.loops']))


def small_camera(preset):
    """The preset's intrinsics scaled to about SMALL_CAMERA_WIDTH px wide, at least
    SMALL_CAMERA_MIN_HEIGHT px high (pixel centres kept)."""
    from satloc.sim.config import CAMERA_PRESETS
    cam = CAMERA_PRESETS[preset]
    f = max(SMALL_CAMERA_WIDTH / float(cam['width']), SMALL_CAMERA_MIN_HEIGHT / float(cam['height']))
    return {'width': int(round(cam['width'] * f)), 'height': int(round(cam['height'] * f)),
            'fx': round(cam['fx'] * f, 3), 'fy': round(cam['fy'] * f, 3),
            'cx': round((cam['cx'] + 0.5) * f - 0.5, 3), 'cy': round((cam['cy'] + 0.5) * f - 0.5, 3),
            'baseline_m': cam['baseline_m'], 'height_m': cam['height_m'], 'pitch_deg': cam['pitch_deg']}


def _roads(p, length, shared):
    if p['style'] in FILE_STYLES:
        source, rel = FILE_STYLES[p['style']]
        path = os.path.join(shared, rel)
        if not os.path.isfile(path):
            raise DrawError('style %s needs the shared data file %s (set SATLOC_SHARED_DATA to the folder '
                            'that holds %s)' % (p['style'], path, rel))
        return {'source': source, 'file': path}
    # The winding roads are steered back inside the extent: a longer route gets more room.
    side = int(min(2400, max(800, 0.5 * length + 600)))
    return {'source': 'procedural', 'procedural': {'style': p['style'], 'extent_m': [side, side]}}


def world_doc(p, small=False, shared=None):
    """The world YAML's content (DESIGN §10 keys) of drawn parameters p."""
    length = route_length(p, small)
    get = lambda prefix: {k[len(prefix):]: v for k, v in p.items() if k.startswith(prefix)}  # noqa: E731
    changes = get('satellite.changes.')
    satellite = {k: v for k, v in get('satellite.').items() if '.' not in k}
    satellite['changes'] = changes
    doc = {
        'seed': p['seed'],
        'roads': _roads(p, length, shared or shared_data_dir()),
        'route': {'length_m': length, 'speed_kph': get('route.speed_kph.'), 'rate_hz': p['route.rate_hz'],
                  'stops': p['route.stops'], 'loops': route_loops(p, small)},
        'traffic': get('traffic.'),
        'scenery': dict(get('scenery.')),
        'markings': get('markings.'),
        'terrain': get('terrain.'),
        'camera': small_camera(p['camera.preset']) if small else {'preset': p['camera.preset']},
        'lighting': get('lighting.'),
        'satellite': satellite,
    }
    if small:
        # 2x2 samples per pixel at this size, for the reason ci_small gives (aliased outlines
        # bias the VO scale at low resolution); the render stays cheap at 320 px.
        doc['sensor'] = {'supersample': 2}
    return doc


def header(seed, index, small, p):
    return ('# satloc worlds draw --seed %d%s: world %d (%s)\n'
            '# Drawn from the seed and the index alone over the whole space of DESIGN §10 (issue 12):\n'
            '# style %s, camera %s%s. See satloc/worlds/draw.py for the ranges.\n'
            % (seed, ' --small' if small else '', index, world_name(index), p['style'], p['camera.preset'],
               ' scaled down, a %g-%g s drive, no loops' % SMALL_DURATION_S if small else ''))


def world_name(index):
    return 'world_%03d' % index


def world_text(seed, index, small=False, shared=None):
    p = draw_params(seed, index)
    return header(seed, index, small, p) + yaml.safe_dump(world_doc(p, small, shared), sort_keys=False,
                                                          default_flow_style=None, width=100)


def draw_worlds(count, seed, out, small=False, shared=None):
    """Writes world_000.yaml ... into out; returns their paths."""
    from satloc.tum import atomic_write_text
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise DrawError('--count must be a whole number >= 1, not %r' % (count,))
    if os.path.exists(out) and not os.path.isdir(out):
        raise DrawError('--out %s: exists and is not a folder' % out)
    os.makedirs(out, exist_ok=True)
    paths = []
    for index in range(count):
        path = os.path.join(out, world_name(index) + '.yaml')
        atomic_write_text(path, world_text(seed, index, small, shared))
        paths.append(path)
    return paths


def params_of(seed, index, small=False):
    """The parameters of a drawn world as worlds.json lists them (PARAM_KEYS): the drawn values,
    with the route's length and loops as the world has them (--small, a real network's cap)."""
    p = draw_params(seed, index)
    out = {k: p[k] for k in PARAM_KEYS}
    out['route.length_m'] = route_length(p, small)
    out['route.loops'] = route_loops(p, small)
    return out
