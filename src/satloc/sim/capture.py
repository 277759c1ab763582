"""The world as the satellite saw it: another capture of the drive's world.

Between the capture and the drive (satellite.changes, shares 0-1):
- markings_repainted: stretches of the marked roads where the capture's dashes lie
  elsewhere (their pattern shifted along the road), and crosswalk ends (crosswalk, stop
  line and arrows) that the capture has farther from the junction;
- markings_missing: stretches of the marked roads without any paint in the capture
  (painted after it). Paint that the capture has and the drive lacks comes from the
  repainted stretches (a moved dash lies where the drive has bare asphalt);
- patches: a share of the road area whose asphalt has another tone in the capture:
  darker where it was fresh at the capture, lighter where the drive's asphalt is the
  fresher (resurfaced after the capture: only the capture is changed, so the drive's
  images stay those of the world as built);
- parked_moved: parked cars that moved (half of them to another parking place along the
  roads, half gone): parked_cars(); satellite.capture_cars adds the moving ones.

The capture's ground is a second native Scene built from a changed copy of the road list
(the PaintChange and Resurfacing rows of road_network.h) and the drive's scenery without
its parked cars, which the capture renders as extra objects where they stood then.
"""
import math
import types

import numpy as np

from satloc.sim import scenery

# Materials of the parts of a car (scenery.car); no other static uses them.
CAR_MATERIALS = (scenery.PAINT, scenery.GLASS, scenery.RUBBER)
CAR_ROWS = 6
STRETCH_M = (20.0, 60.0)   # stretches of changed markings
PATCH_M = (8.0, 40.0)      # resurfaced patches, along the road
DASH_SHIFT_M = (3.0, 9.0)  # dashes 3 m long every 12 m: a shift in 3-9 m misses the old dash
CROSSWALK_SHIFT_M = (2.0, 5.0)
DARKER, LIGHTER = (0.55, 0.75), (1.3, 1.6)


def _length(points):
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


def _stretches(length, lo, hi, rng):
    """Consecutive intervals (s0, s1) covering [0, length], each lo-hi metres long (the
    last one shorter)."""
    cuts = [0.0]
    while cuts[-1] < length:
        cuts.append(min(length, cuts[-1] + rng.uniform(lo, hi)))
    return list(zip(cuts[:-1], cuts[1:]))


def _take(weights, share, rng, taken=None):
    """Indices, in a random order, whose weights add up to `share` of the total (the last
    one may pass it), skipping those already `taken`."""
    weights = np.asarray(weights, float)
    goal, got, out = share * weights.sum(), 0.0, []
    for i in rng.permutation(len(weights)):
        if got >= goal - 1e-9:
            break
        if taken is not None and i in taken:
            continue
        out.append(int(i))
        got += weights[i]
    return out


def _marked(road):
    return bool(road['centre_line'] or road['edge_lines'] or road['lanes'] > 2 or
                road.get('crosswalk_start') or road.get('crosswalk_end'))


def changed_roads(roads, changes, rng):
    """A copy of `roads` (Network.render_roads()) with the capture's changes; the drive's
    dicts are not modified."""
    roads = [dict(r) for r in roads]
    lengths = [_length(r['points']) for r in roads]
    # Markings: stretches of the marked roads; the missing ones first, then the repainted
    # ones among the rest.
    pieces = [(k, s0, s1) for k, r in enumerate(roads) if _marked(r)
              for s0, s1 in _stretches(lengths[k], *STRETCH_M, rng)]
    weights = [s1 - s0 for _, s0, s1 in pieces]
    missing = _take(weights, changes['markings_missing'], rng)
    repainted = _take(weights, changes['markings_repainted'], rng, taken=set(missing))
    paint = [[] for _ in roads]
    for i in missing:
        k, s0, s1 = pieces[i]
        paint[k].append((s0, s1, 0.0, 1.0))
    for i in repainted:
        k, s0, s1 = pieces[i]
        paint[k].append((s0, s1, rng.uniform(*DASH_SHIFT_M), 0.0))
    for k, r in enumerate(roads):
        for end in ('start', 'end'):
            if r.get('crosswalk_' + end) and rng.random() < changes['markings_repainted']:
                r['clear_' + end] = r.get('clear_' + end, 0.0) + rng.uniform(*CROSSWALK_SHIFT_M)
    # Resurfaced patches: a share of the road area in tiles that cover the asphalt, each
    # stretch either in one piece or as its two halves (one lane side each).
    tiles = []
    for k, r in enumerate(roads):
        half = 0.5 * r['width']
        for s0, s1 in _stretches(lengths[k], *PATCH_M, rng):
            sides = [(-half, half)] if rng.random() < 0.5 else [(-half, 0.0), (0.0, half)]
            tiles += [(k, s0, s1, lo, hi) for lo, hi in sides]
    patch = [[] for _ in roads]
    for i in _take([(t[2] - t[1]) * (t[4] - t[3]) for t in tiles], changes['patches'], rng):
        k, s0, s1, lo, hi = tiles[i]
        patch[k].append((s0, s1, lo, hi, rng.uniform(*(DARKER if rng.random() < 0.5 else LIGHTER))))
    for k, r in enumerate(roads):
        r['paint_changes'] = np.array(paint[k], float).reshape(-1, 4)
        r['resurfaced'] = np.array(patch[k], float).reshape(-1, 5)
    return roads


def split_parked(world):
    """(the statics without the parked cars, the parked cars' rows: P x 6 x 14, in the
    order of world.parked)."""
    rows = world.statics
    car = np.isin(rows[:, 11], CAR_MATERIALS) if len(rows) else np.zeros(0, bool)
    cars = rows[car].reshape(-1, CAR_ROWS, rows.shape[1] if len(rows) else 14)
    if len(cars) != len(world.parked):
        raise RuntimeError('capture: %d car bodies among the statics for %d parked cars'
                           % (len(cars), len(world.parked)))
    return rows[~car], cars


def parking_place(world, rng, taken, tries=20):
    """(x, y, yaw) of a place where a car can park (as scenery.place_statics puts them),
    inside the satellite image and 6 m or more (a car's length and a gap) from the places
    `taken` (K x 2); None if none found."""
    edges = world.net.edges
    lengths = np.array([_length(e['points']) for e in edges])
    (x0, y0), (w, h) = world.sat_origin, world.sat_size
    res = float(world.world['satellite']['resolution_m'])
    for _ in range(tries):
        k = int(rng.choice(len(edges), p=lengths / lengths.sum()))
        e = edges[k]
        if lengths[k] <= 20.0:
            continue
        s = rng.uniform(10.0, lengths[k] - 10.0)
        side = 1.0 if rng.random() < 0.5 else -1.0
        px, py, ph = scenery._along(e['points'], np.array([s]))
        off = 0.5 * e['width'] + (0.6 if e['side'] == 1 else 0.9)
        x, y = px[0] - math.sin(ph[0]) * side * off, py[0] + math.cos(ph[0]) * side * off
        if not (x0 < x < x0 + w * res and y0 < y < y0 + h * res):
            continue
        if len(taken) and np.min(np.hypot(taken[:, 0] - x, taken[:, 1] - y)) < 6.0:
            continue
        nearest, _, _, _ = world.road_scene.road_query(np.array([[x, y]]))
        if nearest[0] == k:
            return x, y, ph[0] + (0.0 if side < 0 else math.pi)
    return None


def parked_cars(world, rng):
    """Rows of the parked cars at the capture: those that did not move are the drive's own
    rows; a share satellite.changes.parked_moved moved, half of them to another parking
    place along the roads, the other half gone."""
    moved = float(world.world['satellite']['changes']['parked_moved'])
    _, parked = split_parked(world)
    # A moved car parks away from every place of the drive's parked cars (their own,
    # which they left, too) and from the places taken before it.
    taken = np.array([(x, y) for x, y, _, _ in world.parked], float).reshape(-1, 2)
    rows = []
    for colour, car_rows in zip([c for _, _, _, c in world.parked], parked):
        if rng.random() >= moved:
            rows += car_rows.tolist()
        elif rng.random() < 0.5:
            place = parking_place(world, rng, taken)
            if place is not None:
                px, py, yaw = place
                taken = np.vstack([taken, [px, py]])
                rows += scenery.car(px, py, float(world.height([px], [py])[0]), yaw, scenery.CAR_COLOURS[colour],
                                    int(rng.integers(1, 2**31)))
    return np.array(rows, float).reshape(-1, 14)


def capture_scene(world, rng):
    """The native Scene of the capture: the changed roads, the drive's terrain and its
    scenery without the parked cars (satellite.capture_cars gives those of the capture)."""
    changes = world.world['satellite']['changes']
    statics, _ = split_parked(world)
    roads = changed_roads(world.net.render_roads(), changes, rng)
    # The drive's light (the capture's sun is an argument of render_ortho), so that the two
    # scenes give the same pixels where nothing changed.
    scene = world.native.Scene(roads, world.hills[0], world.hills[1], statics, int(world.world['seed']),
                               **world.scene.lighting)
    if world.world['orthophoto']:
        # The photo is the ground of both captures (its markings are its own): drape it as
        # the drive's scene has it (World._drape sets it on the `scene` of its argument).
        type(world)._drape(types.SimpleNamespace(scene=scene, world=world.world, geo_origin=world.geo_origin),
                           world.world['orthophoto'])
    return scene
