"""Tests of the change between the satellite capture and the drive (satellite.changes):
the capture's own ground (markings repainted or missing, resurfaced patches) and its
parked cars, against the drive's scene, on a small village with every marking."""
import os
import sys

import numpy as np
import pytest
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, 'src'))

from sim_marker import needs_sim  # noqa: E402

VILLAGE = {'seed': 5, 'roads': {'procedural': {'style': 'village', 'extent_m': [400, 400]}},
           'route': {'length_m': 150}, 'markings': {'density': 1.0},
           'traffic': {'moving_per_km': 0, 'parked_per_km': 60}, 'satellite': {'margin_m': 20}}
NONE = {'markings_repainted': 0.0, 'markings_missing': 0.0, 'patches': 0.0, 'parked_moved': 0.0}
RES = 0.25


@pytest.fixture(scope='module')
def world(tmp_path_factory):
    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    path = str(tmp_path_factory.mktemp('capture') / 'world.yaml')
    with open(path, 'w') as f:
        yaml.safe_dump(VILLAGE, f)
    w = World(load_world(path))
    assert len(w.parked) >= 10
    return w


def _renders(w, changes, seed=1):
    """Ortho renders (linear RGB, labels) of the whole network: the drive's scene, and the
    capture's scene with the drive's parked cars (so that only the ground can differ)."""
    from satloc.sim import capture
    w.world['satellite']['changes'] = dict(NONE, **changes)
    scene = capture.capture_scene(w, np.random.default_rng(seed))
    _, cars = capture.split_parked(w)
    pts = np.vstack([e['points'] for e in w.net.edges])
    lo, hi = pts.min(0) - 10.0, pts.max(0) + 10.0
    size = (int((hi[0] - lo[0]) / RES), int((hi[1] - lo[1]) / RES))
    drive, _, drive_label = w.scene.render_ortho(np.zeros((0, 14)), lo[0], lo[1], size[0], size[1], RES, 1)
    capt, _, capt_label = scene.render_ortho(cars.reshape(-1, 14), lo[0], lo[1], size[0], size[1], RES, 1)
    return drive, capt, (drive_label == 1) & (capt_label == 1)


def _paint(rgb, road):
    """Painted pixels of the asphalt: paint (albedo 0.66-0.68) is several times brighter
    than the brightest asphalt (0.085 with grit up to about 2.6 times that)."""
    lum = rgb.mean(axis=2)
    return road & (lum > 3.0 * np.median(lum[road]))


@needs_sim
def test_without_changes_the_capture_ground_is_the_drives(world):
    drive, capt, road = _renders(world, {})
    assert road.sum() > 50000
    assert np.array_equal(drive, capt)
    assert _paint(drive, road).sum() > 3000   # the markings that the other tests change


@needs_sim
def test_missing_markings_are_absent_from_the_capture(world):
    drive, capt, road = _renders(world, {'markings_missing': 1.0})
    before, after = _paint(drive, road), _paint(capt, road)
    print('painted pixels: drive %d, capture %d where the drive has paint' % (before.sum(), (after & before).sum()))
    assert (after & before).sum() < 0.01 * before.sum()
    # Half of the marked length missing: about half the paint gone (stretches of 20-60 m).
    drive, capt, road = _renders(world, {'markings_missing': 0.5})
    before, after = _paint(drive, road), _paint(capt, road)
    kept = (after & before).sum() / before.sum()
    print('markings_missing 0.5: %.2f of the paint kept' % kept)
    assert 0.3 < kept < 0.7


@needs_sim
def test_repainted_markings_lie_elsewhere(world):
    drive, capt, road = _renders(world, {'markings_repainted': 1.0})
    before, after = _paint(drive, road), _paint(capt, road)
    moved_in = (after & ~before).sum() / before.sum()     # paint where the drive has none
    print('repainted: %.2f of the drive paint kept, %.2f new' % ((after & before).sum() / before.sum(), moved_in))
    assert moved_in > 0.1
    assert (after & before).sum() < 0.95 * before.sum()


@needs_sim
@pytest.mark.parametrize('share', [0.1, 0.3])
def test_patches_change_the_asphalt_tone_over_their_share(world, share):
    """Patches are drawn until their area reaches the share of the road area: the share of
    asphalt pixels whose tone changed by more than 15 % (patch tones are 0.55-0.75 or
    1.3-1.6) is the share, within 0.03: one tile more (at most 40 m x 8 m, about 1 % of
    this network's 4.9 km x 7 m), asphalt where another road is the nearest at junctions,
    and anti-aliased patch borders."""
    drive, capt, road = _renders(world, {'patches': share})
    ratio = capt.mean(axis=2)[road] / np.maximum(drive.mean(axis=2)[road], 1e-9)
    changed = float(np.mean(np.abs(ratio - 1.0) > 0.15))
    print('patches %.2f: %.3f of the asphalt changed' % (share, changed))
    assert abs(changed - share) < 0.03
    assert np.all((ratio > 0.5) & (ratio < 1.65))


def _car_bodies(rows):
    """(x, y) of the car bodies (the paint boxes of scenery.car) among primitive rows."""
    from satloc.sim import scenery
    rows = np.asarray(rows).reshape(-1, 14)
    return rows[rows[:, 11] == scenery.PAINT][:, 1:3]


@needs_sim
def test_parked_cars_stay_or_move_with_their_share(world):
    from satloc.sim import capture
    parked = np.array([(x, y) for x, y, _, _ in world.parked])

    def nearest(share):
        world.world['satellite']['changes'] = dict(NONE, parked_moved=share)
        cars = _car_bodies(capture.parked_cars(world, np.random.default_rng(2)))
        return np.array([np.min(np.hypot(*(cars - p).T)) if len(cars) else np.inf for p in parked]), len(cars)

    stay, _ = nearest(0.0)
    assert np.all(stay < 1e-9)           # every parked car where the drive has it
    moved, count = nearest(1.0)
    assert np.all(moved > 1.0)           # none left at its place
    # Half of the moved ones park elsewhere (the rest are gone).
    assert 0.25 * len(parked) <= count <= 0.75 * len(parked)
