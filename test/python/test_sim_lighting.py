"""The simulator's light keys (issue 24): lighting.* for the drive, satellite.sun_* for the
capture, as World and render_satellite hand them to the renderer."""
import math
import os
import sys

import numpy as np
import pytest
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, 'src'))

from sim_marker import needs_sim  # noqa: E402

# A short drive among buildings only (no trees, poles, cars): flat, so that a shadow's
# offset on the ground is the building's height over tan(elevation).
BUILDINGS = {'seed': 5, 'roads': {'procedural': {'style': 'village', 'extent_m': [300, 300]}},
             'route': {'length_m': 40, 'speed_kph': {'mean': 40, 'min': 30, 'max': 50}},
             'terrain': {'hill_amplitude_m': 0},
             'scenery': {'trees_per_km': 0, 'buildings_per_km': 60, 'poles_per_km': 0, 'bushes_per_km': 0,
                         'guard_rails': False},
             'traffic': {'moving_per_km': 0, 'parked_per_km': 0},
             'satellite': {'margin_m': 40, 'misregistration_m': 0.0, 'blur_px': 0.0, 'appearance_shift': 0.0,
                           'jpeg_quality': 95}}


def load(tmp_path, doc, **sections):
    from satloc.sim.config import load_world
    doc = {k: (dict(v) if isinstance(v, dict) else v) for k, v in doc.items()}
    for key, value in sections.items():
        doc.setdefault(key, {}).update(value)
    path = str(tmp_path / 'world.yaml')
    with open(path, 'w') as f:
        yaml.safe_dump(doc, f)
    return load_world(path)


def test_compass_bearings_become_map_angles():
    from satloc.sim.builder import compass_to_map, map_to_compass
    for bearing, angle in ((0, 90), (90, 0), (180, 270), (270, 180), (30, 60), (-45, 135)):
        assert compass_to_map(bearing) == pytest.approx(math.radians(angle))
        assert map_to_compass(compass_to_map(bearing)) == pytest.approx(bearing % 360)


@needs_sim
def test_drive_light_keys_reach_the_scene_and_leave_the_world_as_drawn(tmp_path):
    from satloc.sim.builder import World
    drawn = World(load(tmp_path, BUILDINGS))
    given = World(load(tmp_path, BUILDINGS, lighting={'sun_azimuth_deg': 90.0, 'sun_elevation_deg': 30.0,
                                                      'ambient': 0.3, 'shadows': False}))
    light = given.scene.lighting
    assert light['sun_azimuth'] == pytest.approx(0.0) and light['sun_elevation'] == pytest.approx(math.radians(30))
    assert light['ambient'] == pytest.approx(0.3) and light['shadows'] is False
    assert drawn.scene.lighting['shadows'] is True and drawn.scene.lighting['ambient'] == pytest.approx(0.42)
    assert drawn.scene.lighting['sun_elevation'] == pytest.approx(math.radians(50))
    # The seed's draw of the azimuth happens either way: the rest of the world is the same.
    assert np.array_equal(drawn.statics, given.statics)
    assert np.array_equal(np.array(drawn.poses), np.array(given.poses))
    assert drawn.traffic.rows_at(5, drawn.height) == given.traffic.rows_at(5, given.height)


def _shadow_direction(world, rng_seed):
    """Compass bearing (deg) of the shadows in the satellite image: the bearing whose
    predicted shadows (each building's footprint swept its height over tan(elevation)
    along it) best overlap the pixels that the shadows darken."""
    import copy

    import cv2

    from satloc.sim import satellite
    from satloc.sim.builder import World
    off = copy.deepcopy(world)
    off['lighting']['shadows'] = False
    images = []
    for doc in (world, off):
        w = World(doc)
        img, _, _, _ = satellite.render_satellite(w, np.random.default_rng(rng_seed))
        images.append(img.astype(float).sum(axis=2))
    dark = images[0] < 0.8 * images[1]
    assert dark.sum() > 200, 'no shadow in the satellite image'
    res = float(world['satellite']['resolution_m'])
    (x0, y0), h = w.sat_origin, img.shape[0]
    reach = 1.0 / math.tan(math.radians(world['satellite']['sun_elevation_deg']))

    def predicted(bearing):
        b = math.radians(bearing)
        mask = np.zeros(dark.shape, np.uint8)
        for shape, cx, cy, cz, yaw, hx, hy, hz in w.statics[:, :8]:
            c, s_ = math.cos(yaw), math.sin(yaw)
            corners = [(cx + c * u - s_ * v, cy + s_ * u + c * v) for u in (-hx, hx) for v in (-hy, hy)]
            shift = reach * (cz + hz) * np.array([math.sin(b), math.cos(b)])
            pts = np.array(corners + [tuple(np.add(p, shift)) for p in corners])
            px = np.c_[(pts[:, 0] - x0) / res, h - (pts[:, 1] - y0) / res]
            cv2.fillConvexPoly(mask, cv2.convexHull(np.round(px * 16).astype(np.int32)), 1, cv2.LINE_8, 4)
        return mask.astype(bool)
    scores = [(np.sum(predicted(b) & dark) / np.sum(predicted(b) | dark), b) for b in range(0, 360, 2)]
    return max(scores)[1]


@needs_sim
@pytest.mark.parametrize('drive,capture,expected', [(200.0, 90.0, 270.0), (0.0, None, 300.0)])
def test_satellite_shadows_point_away_from_the_capture_sun(tmp_path, drive, capture, expected):
    """A capture sun in the east casts the shadows west; without satellite.sun_azimuth_deg
    the capture's sun stands 120 deg clockwise from the drive's (north: 120, shadows to 300)."""
    world = load(tmp_path, BUILDINGS, lighting={'sun_azimuth_deg': drive},
                 satellite=dict(BUILDINGS['satellite'], sun_azimuth_deg=capture, sun_elevation_deg=40.0))
    bearing = _shadow_direction(world, 1)
    print('shadows at bearing %.1f deg (expected %.0f)' % (bearing, expected))
    assert abs((bearing - expected + 180) % 360 - 180) <= 4
