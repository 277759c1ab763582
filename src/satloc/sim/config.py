"""World description (DESIGN §10): defaults, presets, validation and path resolution.

A world YAML overrides the defaults key by key. Unknown keys and values of the wrong
type are errors that name the key and the file, because a typo that silently falls back
to a default would produce a different drive than the user asked for.
"""
import copy
import os

import yaml


class WorldError(Exception):
    """A bad world description; the message names the file and the key."""


# Every key the simulator knows, with its default. DESIGN §10's keys are fixed; the rest
# are additions with defaults (documented in the preset YAMLs).
DEFAULTS = {
    'seed': 1,
    'roads': {
        'source': 'procedural',            # procedural | osm | geojson | trajectory
        'file': None,                      # input file of the osm/geojson/trajectory sources
        'procedural': {'style': 'rural', 'extent_m': [1500, 1500]},
        'geo_origin': {'lat': 40.52, 'lon': -74.46},
        'lane_width_m': 3.5,               # lanes of roads whose source gives no width
    },
    'orthophoto': None,
    'orthophoto_resolution_m': 0.15,       # grid the orthophoto is resampled to for draping
    'route': {'length_m': 2000, 'speed_kph': {'mean': 48, 'min': 25, 'max': 65}, 'rate_hz': 10,
              'stops': 0.2,                # share of junctions where the car stops
              'loops': 0},                 # revisits of roads driven before (issue 12)
    'traffic': {'moving_per_km': 8, 'parked_per_km': 15},
    'scenery': {'trees_per_km': 80, 'buildings_per_km': 10, 'poles_per_km': 20,
                'bushes_per_km': 40, 'guard_rails': True},
    'markings': {'density': 0.3},
    'terrain': {'hill_amplitude_m': 4, 'hill_wavelength_m': 500},
    'camera': {'preset': 'bumblebee2'},
    'sensor': {'noise_sigma': 1.2, 'vignetting': 0.25, 'exposure_variation': 0.08,
               'supersample': 1,
               'exposure_ms': 2.0,         # shutter time: motion blur of the drive's motion
               # plumb_bob k1 k2 p1 p2 k3 of image_raw with --raw (a 3.8 mm lens' barrel)
               'raw_distortion': [-0.28, 0.11, 0.0004, -0.0003, -0.02]},
    'vehicle': {'lateral_wander_m': 0.15, 'pitch_noise_deg': 0.3, 'roll_noise_deg': 0.2,
                # What a car can do (issue 12): the route obeys these on its ground truth.
                'min_turn_radius_m': 5.0, 'max_yaw_rate_deg_s': 45.0, 'max_lateral_acc_mps2': 3.0,
                'max_accel_mps2': 2.5, 'max_decel_mps2': 4.0},
    # The sun of the drive; the satellite capture has its own (another time of day). An
    # azimuth of null is drawn from the seed (the drive's), or set 120 deg from the drive's
    # (the capture's).
    'lighting': {'sun_elevation_deg': 50.0, 'sun_azimuth_deg': None, 'ambient': 0.42, 'shadows': True},
    'satellite': {'resolution_m': 0.25, 'blur_px': 1.0, 'misregistration_m': 0.5, 'jpeg_quality': 80,
                  'appearance_shift': 0.3, 'margin_m': 60, 'patches': False,
                  'sun_elevation_deg': 65.0, 'sun_azimuth_deg': None,
                  # What changed between the capture and the drive (shares, 0-1).
                  'changes': {'markings_repainted': 0.1, 'markings_missing': 0.05, 'patches': 0.05,
                              'parked_moved': 0.4}},
    'gps': {'enabled': False, 'rate_hz': 1, 'sigma_m': 5, 'outage_fraction': 0.0},
    'gt_disparity_every': 10,
}

CAMERA_PRESETS = {
    # Point Grey BumbleBee2 BB2-08S2C-38: 1024x768 colour, 3.8 mm lens (f about 817 px),
    # 12 cm baseline; mounted 1.7 m high, facing forward, parallel to the ground.
    'bumblebee2': {'width': 1024, 'height': 768, 'fx': 817.0, 'fy': 817.0, 'cx': 511.5, 'cy': 383.5,
                   'baseline_m': 0.12, 'height_m': 1.7, 'pitch_deg': 0.0},
    # The KITTI rig's left grey camera (sequence 00's calibration), 1.65 m high.
    'kitti': {'width': 1242, 'height': 375, 'fx': 718.856, 'fy': 718.856, 'cx': 607.1928, 'cy': 185.2157,
              'baseline_m': 0.537, 'height_m': 1.65, 'pitch_deg': 0.0},
    # A low-cost wide-angle rig (VGA, 20 cm baseline), 1.3 m high and tilted 3 deg up.
    'wide640': {'width': 640, 'height': 480, 'fx': 400.0, 'fy': 400.0, 'cx': 319.5, 'cy': 239.5,
                'baseline_m': 0.20, 'height_m': 1.3, 'pitch_deg': -3.0},
    # An HD automotive rig, 30 cm baseline, 1.5 m high.
    'hd720': {'width': 1280, 'height': 720, 'fx': 900.0, 'fy': 900.0, 'cx': 639.5, 'cy': 359.5,
              'baseline_m': 0.30, 'height_m': 1.5, 'pitch_deg': 0.0},
}
CAMERA_KEYS = ('width', 'height', 'fx', 'fy', 'cx', 'cy', 'baseline_m', 'height_m', 'pitch_deg')

# Keys whose value is a free-form mapping or may be null (not checked key by key).
_OPEN = {('orthophoto',), ('roads', 'file'), ('camera',)}

PRESET_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'presets')
PRESETS = ('ci_small', 'demo', 'paper_2km', 'urban')


def _type_name(value):
    return type(value).__name__


def _merge(base, override, path, source):
    """Overrides `base` with `override`, checking keys and types against the defaults."""
    if not isinstance(override, dict):
        raise WorldError('%s: %s must be a mapping, not %s' % (source, '.'.join(path) or 'the file',
                                                                _type_name(override)))
    out = copy.deepcopy(base)
    for key, value in override.items():
        where = '.'.join(path + (str(key),))
        if key not in base:
            raise WorldError('%s: unknown key %s (known: %s)' % (source, where, ', '.join(sorted(base))))
        default = base[key]
        if path + (key,) in _OPEN or default is None:
            out[key] = value
        elif isinstance(default, dict):
            out[key] = _merge(default, value, path + (key,), source)
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise WorldError('%s: %s must be true or false, not %r' % (source, where, value))
            out[key] = value
        elif isinstance(default, (int, float)):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise WorldError('%s: %s must be a number, not %r' % (source, where, value))
            out[key] = value
        elif isinstance(default, list):
            if not isinstance(value, list) or len(value) != len(default) or \
                    not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise WorldError('%s: %s must be a list of %d numbers, not %r' % (source, where, len(default), value))
            out[key] = value
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise WorldError('%s: %s must be a string, not %r' % (source, where, value))
            out[key] = value
        else:
            out[key] = value
    return out


def _read_yaml(path):
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.safe_load(f)
    except OSError as e:
        raise WorldError('%s: cannot read the world file (%s)' % (path, e.strerror))
    except UnicodeDecodeError as e:
        raise WorldError('%s: not UTF-8 text (%s)' % (path, e))
    except yaml.YAMLError as e:
        raise WorldError('%s: not valid YAML (%s)' % (path, str(e).splitlines()[0]))
    except Exception as e:  # noqa: B902
        # PyYAML's constructors raise ValueError, IndexError, TypeError ... on a bad explicit
        # tag (!!float "", !!int x): fuzzing found them.
        raise WorldError('%s: not valid YAML (%s: %s)' % (path, type(e).__name__, e))
    return {} if data is None else data


def resolve_camera(camera, source):
    """Returns the full camera dict from a preset name or explicit intrinsics."""
    if not isinstance(camera, dict):
        raise WorldError('%s: camera must be a mapping' % source)
    cam = {}
    if 'preset' in camera:
        if camera['preset'] not in CAMERA_PRESETS:
            raise WorldError('%s: camera.preset %r is unknown (known: %s)' % (source, camera['preset'],
                                                                             ', '.join(CAMERA_PRESETS)))
        cam.update(CAMERA_PRESETS[camera['preset']])
    for key, value in camera.items():
        if key == 'preset':
            continue
        if key not in CAMERA_KEYS:
            raise WorldError('%s: unknown key camera.%s (known: preset, %s)' % (source, key, ', '.join(CAMERA_KEYS)))
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise WorldError('%s: camera.%s must be a number, not %r' % (source, key, value))
        cam[key] = float(value)
    missing = [k for k in CAMERA_KEYS if k not in cam]
    if missing:
        raise WorldError('%s: camera needs %s (or a preset: %s)' % (source, ', '.join(missing), ', '.join(CAMERA_PRESETS)))
    cam['width'], cam['height'] = int(cam['width']), int(cam['height'])
    if cam['width'] < 16 or cam['height'] < 16 or cam['fx'] <= 0 or cam['fy'] <= 0 or cam['baseline_m'] <= 0:
        raise WorldError('%s: camera: width/height >= 16 and positive fx, fy, baseline_m are required' % source)
    return cam


def _check_ranges(world, source):
    def need(cond, what):
        if not cond:
            raise WorldError('%s: %s' % (source, what))
    need(world['roads']['source'] in ('procedural', 'osm', 'geojson', 'trajectory'),
         'roads.source must be procedural, osm, geojson or trajectory, not %r' % world['roads']['source'])
    need(world['roads']['procedural']['style'] in ('rural', 'village', 'urban', 'mixed'),
         'roads.procedural.style must be rural, village, urban or mixed')
    if world['roads']['source'] != 'procedural':
        need(isinstance(world['roads']['file'], str), 'roads.file is required for roads.source: %s'
             % world['roads']['source'])
    need(world['route']['length_m'] > 0, 'route.length_m must be positive')
    sp = world['route']['speed_kph']
    need(0 < sp['min'] <= sp['mean'] <= sp['max'], 'route.speed_kph needs 0 < min <= mean <= max')
    need(world['route']['rate_hz'] > 0, 'route.rate_hz must be positive')
    need(world['satellite']['resolution_m'] > 0, 'satellite.resolution_m must be positive')
    need(1 <= world['satellite']['jpeg_quality'] <= 100, 'satellite.jpeg_quality must be in 1..100')
    need(world['terrain']['hill_wavelength_m'] > 0, 'terrain.hill_wavelength_m must be positive')
    need(0 <= world['markings']['density'] <= 1, 'markings.density must be in [0, 1]')
    need(int(world['gt_disparity_every']) >= 1, 'gt_disparity_every must be >= 1')
    need(int(world['sensor']['supersample']) >= 1, 'sensor.supersample must be >= 1')
    need(isinstance(world['seed'], int), 'seed must be an integer')
    need(0 <= world['route']['stops'] <= 1, 'route.stops must be in [0, 1]')
    need(isinstance(world['route']['loops'], int) and world['route']['loops'] >= 0,
         'route.loops must be a whole number >= 0')
    need(world['sensor']['exposure_ms'] >= 0, 'sensor.exposure_ms must be >= 0')
    veh = world['vehicle']
    for key in ('min_turn_radius_m', 'max_yaw_rate_deg_s', 'max_lateral_acc_mps2', 'max_accel_mps2',
                'max_decel_mps2'):
        need(veh[key] > 0, 'vehicle.%s must be positive' % key)
    for where, sun in (('lighting', world['lighting']), ('satellite', world['satellite'])):
        need(0 < sun['sun_elevation_deg'] <= 90, '%s.sun_elevation_deg must be in (0, 90]' % where)
        az = sun['sun_azimuth_deg']
        need(az is None or (isinstance(az, (int, float)) and not isinstance(az, bool)),
             '%s.sun_azimuth_deg must be a number of degrees or null, not %r' % (where, az))
    need(0 <= world['lighting']['ambient'] <= 2, 'lighting.ambient must be in [0, 2]')
    for key, share in world['satellite']['changes'].items():
        need(0 <= share <= 1, 'satellite.changes.%s must be a share in [0, 1]' % key)


def load_world(path=None, preset=None, seed=None):
    """Returns the fully resolved world dict (defaults + preset or file + seed).

    Relative file paths are made absolute against the folder of the YAML that named them.
    """
    if (path is None) == (preset is None):
        raise WorldError('give either a preset or a world file')
    if preset is not None:
        if preset not in PRESETS:
            raise WorldError('unknown preset %r (known: %s)' % (preset, ', '.join(PRESETS)))
        path = os.path.join(PRESET_DIR, preset + '.yaml')
    source = path
    data = _read_yaml(path)
    world = _merge(DEFAULTS, data, (), source)
    if seed is not None:
        world['seed'] = int(seed)
    world['camera'] = resolve_camera(world['camera'], source)
    _check_ranges(world, source)
    base = os.path.dirname(os.path.abspath(path))
    for holder, key in ((world['roads'], 'file'), (world, 'orthophoto')):
        value = holder[key]
        if isinstance(value, str) and not os.path.isabs(value):
            holder[key] = os.path.normpath(os.path.join(base, value))
    for holder, key in ((world['roads'], 'file'), (world, 'orthophoto')):
        value = holder[key]
        if value is not None and not (isinstance(value, str) and os.path.isfile(value)):
            raise WorldError('%s: %s: file not found: %s' % (source, 'roads.file' if key == 'file' else key, value))
    world['_source'] = os.path.abspath(path)
    return world
