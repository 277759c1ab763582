"""3D scenery and traffic as renderer primitives (rows of satloc._sim.PRIMITIVE_COLUMNS).

Columns: shape, cx, cy, cz, yaw, hx, hy, hz, r, g, b, material, seed, label.
Shapes: 0 box, 1 vertical cylinder, 2 ellipsoid. Materials: 0 paint, 1 leaves, 2 bark,
3 facade, 4 metal, 5 glass, 6 rubber, 7 sign. Labels: 0 static, 2 moving.
"""
import math

import numpy as np

BOX, CYL, ELL = 0, 1, 2
PAINT, LEAVES, BARK, FACADE, METAL, GLASS, RUBBER, SIGN = range(8)
MOVING = 2

CAR_COLOURS = np.array([[0.6, 0.6, 0.62], [0.05, 0.05, 0.06], [0.7, 0.7, 0.7], [0.35, 0.04, 0.03],
                        [0.05, 0.12, 0.35], [0.2, 0.22, 0.25], [0.55, 0.45, 0.3], [0.1, 0.25, 0.12]])
WALL_COLOURS = np.array([[0.45, 0.36, 0.28], [0.55, 0.52, 0.47], [0.40, 0.20, 0.15], [0.6, 0.58, 0.5],
                         [0.35, 0.35, 0.37]])


def _row(shape, c, yaw, half, colour, material, seed, label=0):
    return [shape, c[0], c[1], c[2], yaw, half[0], half[1], half[2], colour[0], colour[1], colour[2],
            material, seed, label]


def car(x, y, z, yaw, colour, seed, label=0):
    """A car of 4.4 x 1.8 x 1.45 m: body, glass cabin and four wheels."""
    c, s = math.cos(yaw), math.sin(yaw)
    rows = [_row(BOX, (x, y, z + 0.72), yaw, (2.2, 0.9, 0.38), colour, PAINT, seed, label),
            _row(BOX, (x - 0.25 * c, y - 0.25 * s, z + 1.3), yaw, (1.15, 0.8, 0.22), colour, GLASS, seed, label)]
    for fx in (1.35, -1.35):
        for fy in (0.78, -0.78):
            rows.append(_row(BOX, (x + fx * c - fy * s, y + fx * s + fy * c, z + 0.33), yaw, (0.33, 0.13, 0.32),
                             (0.02, 0.02, 0.02), RUBBER, seed, label))
    return rows


def tree(x, y, z, rng, seed):
    h = rng.uniform(2.0, 4.0)
    r = rng.uniform(1.8, 3.8)
    green = np.array([0.05, 0.11, 0.035]) * rng.uniform(0.7, 1.3, 3)
    return [_row(CYL, (x, y, z + h / 2), 0.0, (rng.uniform(0.12, 0.3),) * 2 + (h / 2,),
                 (0.16, 0.11, 0.07), BARK, seed),
            _row(ELL, (x, y, z + h + 0.8 * r), 0.0, (r, r * rng.uniform(0.8, 1.0), r * rng.uniform(0.8, 1.2)),
                 green, LEAVES, seed)]


def bush(x, y, z, rng, seed):
    r = rng.uniform(0.5, 1.3)
    green = np.array([0.06, 0.10, 0.04]) * rng.uniform(0.7, 1.3, 3)
    return [_row(ELL, (x, y, z + 0.5 * r), 0.0, (r, r * 0.9, r * 0.8), green, LEAVES, seed)]


def building(x, y, z, yaw, rng, seed):
    w, d = rng.uniform(8, 20), rng.uniform(8, 16)
    h = rng.uniform(4, 14)
    colour = WALL_COLOURS[rng.integers(len(WALL_COLOURS))] * rng.uniform(0.8, 1.2)
    return [_row(BOX, (x, y, z + h / 2 - 0.3), yaw, (w / 2, d / 2, h / 2 + 0.3), colour, FACADE, seed)]


def pole(x, y, z, yaw, rng, seed, sign):
    h = rng.uniform(4, 8) if not sign else 2.6
    rows = [_row(CYL, (x, y, z + h / 2), 0.0, (0.06 if sign else 0.12,) * 2 + (h / 2,), (0.5, 0.5, 0.52),
                 METAL, seed)]
    if sign:
        colour = [(0.6, 0.05, 0.04), (0.05, 0.15, 0.5), (0.7, 0.55, 0.05)][int(rng.integers(3))]
        rows.append(_row(BOX, (x, y, z + h + 0.35), yaw, (0.04, 0.38, 0.38), colour, SIGN, seed))
    return rows


def guard_rail(points, s0, s1, offset, height, seed):
    """A W-beam rail on posts every 4 m, `offset` metres left (negative: right) of the
    centre line between arc lengths s0 and s1."""
    rows = []
    s = np.arange(s0, s1, 4.0)
    if len(s) < 2:
        return rows
    x, y, h = _along(points, s)
    px, py = x - np.sin(h) * offset, y + np.cos(h) * offset
    z = height(px, py)
    for i in range(len(s)):
        rows.append(_row(BOX, (px[i], py[i], z[i] + 0.35), h[i], (0.06, 0.06, 0.35), (0.35, 0.35, 0.36), METAL, seed))
        if i + 1 < len(s):
            mx, my = 0.5 * (px[i] + px[i + 1]), 0.5 * (py[i] + py[i + 1])
            yaw = math.atan2(py[i + 1] - py[i], px[i + 1] - px[i])
            length = math.hypot(px[i + 1] - px[i], py[i + 1] - py[i])
            rows.append(_row(BOX, (mx, my, 0.5 * (z[i] + z[i + 1]) + 0.62), yaw, (length / 2 + 0.05, 0.04, 0.16),
                             (0.6, 0.61, 0.62), METAL, seed))
    return rows


def _along(points, s):
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    s = np.clip(s, 0.0, cum[-1])
    x = np.interp(s, cum, points[:, 0])
    y = np.interp(s, cum, points[:, 1])
    dx = np.interp(np.minimum(s + 0.5, cum[-1]), cum, points[:, 0]) - np.interp(np.maximum(s - 0.5, 0), cum, points[:, 0])
    dy = np.interp(np.minimum(s + 0.5, cum[-1]), cum, points[:, 1]) - np.interp(np.maximum(s - 0.5, 0), cum, points[:, 1])
    return x, y, np.arctan2(dy, dx)


def place_statics(net, world, rng, scene_roads, height, area):
    """Trees, bushes, buildings, poles and parked cars along every edge inside `area`
    ((xmin, ymin, xmax, ymax)); `scene_roads` answers road queries so nothing stands
    on a road. Returns (rows, parked cars as (x, y, yaw, colour index))."""
    sc = world['scenery']
    tr = world['traffic']
    rows, parked = [], []
    for edge_index, e in enumerate(net.edges):
        pts = e['points']
        length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
        half = e['width'] / 2
        edge_out = half + (e['shoulder_m'] if e['side'] == 0 else 0.2 + e['sidewalk_m'])
        kinds = [('tree', sc['trees_per_km'], (2.5, 14.0)), ('bush', sc['bushes_per_km'], (1.0, 8.0)),
                 ('building', sc['buildings_per_km'], (9.0, 25.0)), ('pole', sc['poles_per_km'], (0.4, 1.2)),
                 ('parked', tr['parked_per_km'], (0.0, 0.0))]
        for kind, per_km, (lo, hi) in kinds:
            n = rng.poisson(per_km * length / 1000.0)
            if n == 0:
                continue
            s = rng.uniform(0, length, n)
            side = np.where(rng.random(n) < 0.5, 1.0, -1.0)
            x, y, h = _along(pts, s)
            if kind == 'parked':
                # Rural: on the shoulder. Streets: half on the curb, as in narrow village
                # streets, so that parked cars never stand in the lane the ego car drives.
                off = half + (0.6 if e['side'] == 1 else 0.9)
                dist = np.full(n, off)
            else:
                dist = edge_out + rng.uniform(lo, hi, n)
            px = x - np.sin(h) * side * dist
            py = y + np.cos(h) * side * dist
            inside = (px > area[0]) & (px < area[2]) & (py > area[1]) & (py < area[3])
            if not np.any(inside):
                continue
            px, py, h, side, s = px[inside], py[inside], h[inside], side[inside], s[inside]
            nearest, _, _, dists = scene_roads.road_query(np.c_[px, py])
            # Trunks keep 2 m off any asphalt, so that some canopies reach over the road edge
            # (in the satellite image they hide it, as real trees do).
            clear = {'tree': 2.0, 'bush': 2.0, 'building': 11.0, 'pole': 0.3, 'parked': -10.0}[kind]
            z = height(px, py)
            for i in range(len(px)):
                # Keep clear of every road's asphalt (the nearest one may be another road).
                if kind != 'parked' and dists[i] - half < clear * (0.5 if kind == 'building' else 1.0):
                    continue
                # Parked cars only along their own road, away from junctions (where a
                # turning car cuts the corner).
                if kind == 'parked' and (nearest[i] != edge_index or not 10.0 < s[i] < length - 10.0):
                    continue
                seed = int(rng.integers(1, 2**31))
                if kind == 'tree':
                    rows += tree(px[i], py[i], z[i], rng, seed)
                elif kind == 'bush':
                    rows += bush(px[i], py[i], z[i], rng, seed)
                elif kind == 'building':
                    rows += building(px[i], py[i], z[i], h[i], rng, seed)
                elif kind == 'pole':
                    rows += pole(px[i], py[i], z[i], h[i] + math.pi / 2, rng, seed, sign=rng.random() < 0.4)
                else:
                    yaw = h[i] + (0.0 if side[i] < 0 else math.pi)
                    colour = int(rng.integers(len(CAR_COLOURS)))
                    parked.append((px[i], py[i], yaw, colour))
                    rows += car(px[i], py[i], z[i], yaw, CAR_COLOURS[colour], seed)
        # Guard rails on the outside of rural bends (radius under 250 m).
        if e['side'] == 0 and sc.get('guard_rails', True):
            d = np.gradient(pts, axis=0)
            heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
            ds = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
            curv = np.convolve(np.gradient(heading) / ds, np.ones(9) / 9.0, 'same')
            cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
            bend = np.abs(curv) > 1 / 250.0
            i = 0
            while i < len(bend):
                if not bend[i]:
                    i += 1
                    continue
                j = i
                while j < len(bend) and bend[j]:
                    j += 1
                side = -1.0 if curv[i] > 0 else 1.0   # the outside of a left bend is the right
                mid = 0.5 * (cum[i] + cum[j - 1])
                cx, cy, _ = _along(pts, np.array([mid]))
                if area[0] < cx[0] < area[2] and area[1] < cy[0] < area[3] and rng.random() < 0.6:
                    rows += guard_rail(pts, cum[i], cum[j - 1], side * (half + e['shoulder_m'] + 0.3), height,
                                       int(rng.integers(1, 2**31)))
                i = j
    return rows, parked


class Traffic:
    """Moving cars along the ego path: ahead in the ego lane and oncoming."""

    def __init__(self, path, lane_w, ego_s, times, world, rng):
        self.path, self.lane_w = path, lane_w
        length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
        self.length = length
        n = rng.poisson(world['traffic']['moving_per_km'] * length / 1000.0)
        self.cars = []
        vmean = world['route']['speed_kph']['mean'] / 3.6
        for _ in range(n):
            oncoming = rng.random() < 0.6
            self.cars.append({
                'oncoming': oncoming,
                's0': float(rng.uniform(30.0, length + (vmean * times[-1] if oncoming else 0.0))),
                'v': float(vmean * rng.uniform(0.7, 1.1)),
                'colour': CAR_COLOURS[int(rng.integers(len(CAR_COLOURS)))],
                'seed': int(rng.integers(1, 2**31))})
        self.ego_s, self.times = ego_s, times

    def rows_at(self, k, height):
        """Primitive rows of the moving cars at frame k."""
        t, ego = self.times[k], self.ego_s[k]
        rows = []
        for c in self.cars:
            if c['oncoming']:
                s = c['s0'] - c['v'] * t
            else:   # never closer than 12 m ahead of the ego car
                s = max(c['s0'] + c['v'] * t, ego + 12.0 + (c['s0'] % 20.0))
            if abs(s - ego) > 200.0 or s < 0.0 or s > self.length:   # off the path: gone
                continue
            x, y, h = _along(self.path, np.array([s]))
            lane = float(np.interp(s, np.arange(len(self.lane_w)) * 0.5, self.lane_w))
            side = 1.0 if c['oncoming'] else -1.0
            px = x[0] - math.sin(h[0]) * side * lane / 2
            py = y[0] + math.cos(h[0]) * side * lane / 2
            yaw = h[0] + (math.pi if c['oncoming'] else 0.0)
            rows += car(px, py, float(height(np.array([px]), np.array([py]))[0]), yaw, c['colour'], c['seed'],
                        label=MOVING)
        return rows
