"""Road networks for the simulator: a graph of junction nodes and road edges (polylines).

Four sources: procedural (rural, village, urban, mixed), OSM (XML, PBF, bz2, read with
pyosmium), GeoJSON LineStrings, and a recorded trajectory (KITTI 3x4 poses or TUM) with
one road built along it. Every edge carries what the renderer needs to draw the road
(width, lanes, side style, markings).
"""
import json
import math

import numpy as np

from satloc.sim.config import WorldError

SHOULDER, CURB = 0, 1

# Drivable OSM highway classes and their default lane counts (both directions).
OSM_LANES = {'motorway': 4, 'trunk': 4, 'primary': 2, 'secondary': 2, 'tertiary': 2, 'unclassified': 2,
             'residential': 2, 'living_street': 1, 'service': 1, 'road': 2,
             'motorway_link': 1, 'trunk_link': 1, 'primary_link': 1, 'secondary_link': 1,
             'tertiary_link': 1}


class Network:
    """Junction nodes (K x 2, map metres) and edges between them."""

    def __init__(self):
        self.nodes = []
        self.edges = []   # dicts: u, v, points (N x 2 from node u to node v), road attributes

    def add_node(self, xy, snap=0.5):
        xy = np.asarray(xy, float)
        for i, n in enumerate(self.nodes):
            if np.hypot(*(n - xy)) < snap:
                return i
        self.nodes.append(xy)
        return len(self.nodes) - 1

    def add_edge(self, points, **attrs):
        points = np.asarray(points, float)
        if len(points) < 2 or _length(points) < 1.0:
            return
        u = self.add_node(points[0])
        v = self.add_node(points[-1])
        points = points.copy()
        points[0], points[-1] = self.nodes[u], self.nodes[v]
        edge = {'u': u, 'v': v, 'points': points, 'width': 7.0, 'lanes': 2, 'side': SHOULDER,
                'sidewalk_m': 0.0, 'shoulder_m': 1.0, 'centre_line': True, 'centre_dashed': True,
                'edge_lines': False, 'paint_wear': 0.3}
        edge.update(attrs)
        self.edges.append(edge)

    def degree(self, node):
        return sum((e['u'] == node) + (e['v'] == node) for e in self.edges)

    def total_length(self):
        return sum(_length(e['points']) for e in self.edges)

    def finish(self, markings_density, rng):
        """Sets junction crosswalks and per-road seeds once the graph is complete."""
        for k, e in enumerate(self.edges):
            e['seed'] = int(rng.integers(1, 2**31))
            for end, node in (('start', e['u']), ('end', e['v'])):
                others = [o['width'] for o in self.edges if o is not e and node in (o['u'], o['v'])]
                e['crosswalk_' + end] = bool(len(others) >= 2 and e['side'] == CURB and
                                             rng.random() < 0.4 + 0.6 * markings_density)
                e['clear_' + end] = (0.5 * max(others) + 1.5) if others else 0.0

    def render_roads(self):
        keys = ('points', 'width', 'lanes', 'side', 'sidewalk_m', 'shoulder_m', 'centre_line', 'centre_dashed',
                'edge_lines', 'crosswalk_start', 'crosswalk_end', 'clear_start', 'clear_end', 'paint_wear', 'seed')
        return [{k: e[k] for k in keys if k in e} for e in self.edges]


def _length(points):
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


def resample(points, step):
    """Points every `step` metres along a polyline (keeps both ends)."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(math.ceil(cum[-1] / step)) + 1)
    s = np.linspace(0.0, cum[-1], n)
    return np.c_[np.interp(s, cum, points[:, 0]), np.interp(s, cum, points[:, 1])]


# --------------------------------------------------------------------------- markings

def _rural_attrs(rng, density, lanes=2):
    return {'width': float(rng.uniform(5.8, 7.0)) if lanes == 2 else 3.6 * lanes, 'lanes': lanes,
            'side': SHOULDER, 'shoulder_m': float(rng.uniform(0.6, 1.6)),
            'centre_line': bool(rng.random() < 0.3 + 0.7 * density), 'centre_dashed': bool(rng.random() < 0.8),
            'edge_lines': bool(rng.random() < density), 'paint_wear': float(rng.uniform(0.2, 0.7) * (1.2 - density))}


def _street_attrs(rng, density, lanes=2, width=None):
    return {'width': float(width or rng.uniform(6.5, 8.0)), 'lanes': lanes, 'side': CURB,
            'sidewalk_m': float(rng.uniform(1.5, 3.0)), 'centre_line': bool(rng.random() < 0.2 + 0.8 * density),
            'centre_dashed': bool(rng.random() < 0.5), 'edge_lines': False,
            'paint_wear': float(rng.uniform(0.1, 0.5) * (1.2 - density))}


# --------------------------------------------------------------------------- procedural

def _winding_road(rng, length, extent, start, heading, wiggle=1.0):
    """A smooth road of `length` m: curvature is low-pass random noise, steered back
    towards the centre when it nears the edge of the extent."""
    step = 5.0
    n = int(length / step) + 1
    pts = [np.asarray(start, float)]
    h, k = heading, 0.0
    half = np.asarray(extent, float) / 2.0
    for _ in range(n):
        k = 0.93 * k + rng.normal(0.0, 0.0009 * wiggle)
        p = pts[-1]
        if np.any(np.abs(p) > 0.8 * half):   # steer back towards the middle
            want = math.atan2(-p[1], -p[0])
            k += 0.004 * math.sin(want - h)
        k = float(np.clip(k, -1 / 60.0, 1 / 60.0))   # no bend tighter than a 60 m radius
        h += k * step
        pts.append(p + step * np.array([math.cos(h), math.sin(h)]))
    return np.array(pts)


def _split_at(points, s_values):
    """Cuts a polyline at the arc lengths `s_values`; returns the pieces."""
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    pieces, start = [], 0.0
    for s in sorted(s_values) + [cum[-1]]:
        inside = (cum > start) & (cum < s)
        a = np.array([np.interp(start, cum, points[:, 0]), np.interp(start, cum, points[:, 1])])
        b = np.array([np.interp(s, cum, points[:, 0]), np.interp(s, cum, points[:, 1])])
        pieces.append(np.vstack([a, points[inside], b]))
        start = s
    return pieces


def _point_at(points, s):
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    p = np.array([np.interp(s, cum, points[:, 0]), np.interp(s, cum, points[:, 1])])
    q = np.array([np.interp(s + 1.0, cum, points[:, 0]), np.interp(s + 1.0, cum, points[:, 1])])
    d = q - p
    return p, math.atan2(d[1], d[0])


def procedural_network(world, rng):
    """A main road of the route's length plus 300 m with side roads (rural, village, mixed),
    or a street grid (urban). With route.loops, some side roads come back onto the main
    road at the next junction (a block), so that the route has roads to come back to; a
    long route gets a larger area (its extent at least sqrt(400 m x main road length)),
    so that its main road does not wind over itself."""
    style = world['roads']['procedural']['style']
    density = world['markings']['density']
    length = world['route']['length_m']
    loops = int(world['route'].get('loops', 0))
    extent = [max(float(e), math.sqrt(400.0 * (length + 300.0))) for e in world['roads']['procedural']['extent_m']]
    net = Network()
    if style == 'urban':
        _urban_grid(net, rng, extent, density, length)
    else:
        main_len = length + 300.0
        start = np.array([-0.35 * extent[0], float(rng.uniform(-0.2, 0.2)) * extent[1]])
        main = _winding_road(rng, main_len, extent, start, float(rng.uniform(-0.4, 0.4)),
                             wiggle=1.0 if style != 'village' else 0.5)
        # Side roads branch off every few hundred metres (T junctions); in a village
        # (or the village stretch of a mixed world) they come every 60-120 m.
        village = (0.0, main_len) if style == 'village' else \
            ((0.35 * main_len, 0.35 * main_len + 450.0) if style == 'mixed' else (0.0, 0.0))
        cuts, s = [], 80.0
        while s < main_len - 60.0:
            cuts.append(s)
            s += rng.uniform(60, 120) if village[0] <= s <= village[1] else \
                (rng.uniform(150, 300) if loops else rng.uniform(250, 500))
        # The main road changes style at the village limits, so cut there too.
        limits = [v for v in village if 0.0 < v < main_len]
        pieces = _split_at(main, sorted(set(cuts + limits)))
        cum = 0.0
        rural = _rural_attrs(rng, density)
        street = _street_attrs(rng, density, width=7.5)
        bounds = sorted(set(cuts + limits))
        taken = {}   # bound index -> the side a block road already uses there
        for i, piece in enumerate(pieces):
            mid = cum + 0.5 * _length(piece)
            in_village = village[0] <= mid <= village[1]
            net.add_edge(piece, **(street if in_village else rural))
            cum += _length(piece)
            if loops and i + 1 < len(bounds) and bounds[i] in cuts:
                side = _block_road(net, rng, main, bounds[i], bounds[i + 1], in_village, density, taken.get(i, 0.0))
                if side:
                    taken[i + 1] = side
                    continue
            if i < len(bounds) and bounds[i] in cuts:
                p, h = _point_at(main, bounds[i])
                side = 1.0 if rng.random() < 0.5 else -1.0
                side = -taken[i] if i in taken else side
                branch_h = h + side * rng.uniform(1.2, 1.9)
                branch_len = rng.uniform(80, 250) if in_village else rng.uniform(150, 400)
                b = _winding_road(rng, branch_len, extent, p, branch_h, wiggle=0.6)
                net.add_edge(b, **(_street_attrs(rng, density) if in_village else _rural_attrs(rng, density * 0.5)))
    net.finish(density, rng)
    return net


def _block_road(net, rng, main, s_a, s_b, in_village, density, forbid=0.0):
    """A road leaving the main road at arc length s_a and coming back onto it at s_b, on
    the outside of the main road's bend between them (not on side `forbid`, where the
    block before ends); returns its side (+1 left), 0 where none fits."""
    from satloc.sim.corners import round_corners
    pa, ha = _point_at(main, s_a)
    pb, hb = _point_at(main, s_b)
    bend = (hb - ha + math.pi) % (2 * math.pi) - math.pi
    if abs(bend) > 1.0 or np.hypot(*(pb - pa)) < 40.0:   # no room for a block there: a side road
        return 0.0
    side = -1.0 if bend > 0 else 1.0
    if side == forbid:
        if abs(bend) > 0.35:
            return 0.0
        side = -side
    depth = float(rng.uniform(50, 90) if in_village else rng.uniform(70, 120))
    na = side * np.array([-math.sin(ha), math.cos(ha)])
    nb = side * np.array([-math.sin(hb), math.cos(hb)])
    corners = np.array([pa, pa + depth * na, pb + depth * nb, pb])
    radius = 0.3 * min(depth, float(np.hypot(*(pb - pa))))
    road, _, _ = round_corners(corners, radius, soft_dev=0.05 * radius)
    attrs = _street_attrs(rng, density) if in_village else _rural_attrs(rng, density * 0.5)
    net.add_edge(resample(road, 5.0), **attrs)
    return side


def _urban_grid(net, rng, extent, density, length):
    """Blocks of 70-120 m with two- and four-lane streets, curbs and sidewalks."""
    span = min(extent[0], max(400.0, math.sqrt(length) * 25.0))
    xs = [-span / 2]
    while xs[-1] < span / 2:
        xs.append(xs[-1] + rng.uniform(70, 120))
    ys = [-span / 2]
    while ys[-1] < span / 2:
        ys.append(ys[-1] + rng.uniform(70, 120))
    jitter = {(i, j): rng.normal(0, 1.5, 2) for i in range(len(xs)) for j in range(len(ys))}
    node = lambda i, j: np.array([xs[i], ys[j]]) + jitter[(i, j)]  # noqa: E731
    wide_x = {i for i in range(len(xs)) if rng.random() < 0.25}
    wide_y = {j for j in range(len(ys)) if rng.random() < 0.25}
    for i in range(len(xs)):
        for j in range(len(ys)):
            if i + 1 < len(xs):   # east-west street along row j
                lanes = 4 if j in wide_y else 2
                net.add_edge(np.vstack([node(i, j), node(i + 1, j)]),
                             **_street_attrs(rng, density, lanes, 13.0 if lanes == 4 else None))
            if j + 1 < len(ys):
                lanes = 4 if i in wide_x else 2
                net.add_edge(np.vstack([node(i, j), node(i, j + 1)]),
                             **_street_attrs(rng, density, lanes, 13.0 if lanes == 4 else None))
    for e in net.edges:
        e['points'] = resample(e['points'], 5.0)


# --------------------------------------------------------------------------- vector sources

def _split_ways(net, ways, lane_width):
    """Adds OSM-like ways (lists of (node id, xy) and tags), split at shared nodes."""
    count = {}
    for nodes, _ in ways:
        for k, (nid, _) in enumerate(nodes):
            count[nid] = count.get(nid, 0) + (2 if k in (0, len(nodes) - 1) else 1)
    for nodes, attrs in ways:
        piece = [nodes[0][1]]
        for k in range(1, len(nodes)):
            piece.append(nodes[k][1])
            if count[nodes[k][0]] > 1 or k == len(nodes) - 1:
                net.add_edge(np.array(piece), **attrs)
                piece = [nodes[k][1]]


def _width_from_tags(highway, lanes_tag, width_tag, lane_width):
    lanes = OSM_LANES.get(highway, 2)
    try:
        lanes = max(1, int(float(str(lanes_tag).split(';')[0]))) if lanes_tag else lanes
    except ValueError:
        pass
    width = lanes * lane_width if lanes > 1 else max(lane_width, 3.5)
    try:
        width = float(str(width_tag).replace('m', '').strip()) if width_tag else width
    except ValueError:
        pass
    return max(2.5, width), lanes


def osm_network(world, rng, to_map):
    """Drivable highway=* ways of an OSM file; `to_map(lat, lon) -> (x, y)`."""
    import osmium
    path = world['roads']['file']
    lane_width = world['roads']['lane_width_m']
    raw = []

    class Handler(osmium.SimpleHandler):
        def way(self, w):
            hw = w.tags.get('highway')
            if hw not in OSM_LANES:
                return
            try:
                nodes = [(n.ref, (n.location.lat, n.location.lon)) for n in w.nodes]
            except osmium.InvalidLocationError:
                nodes = [(n.ref, (n.location.lat, n.location.lon)) for n in w.nodes if n.location.valid()]
            if len(nodes) >= 2:
                raw.append((nodes, hw, w.tags.get('lanes'), w.tags.get('width')))

    try:
        Handler().apply_file(path, locations=True)
    except RuntimeError as e:
        raise WorldError('%s: cannot read the OSM file (%s)' % (path, e))
    if not raw:
        raise WorldError('%s: the OSM file has no drivable road (highway=%s)' % (path, '|'.join(sorted(OSM_LANES))))
    lat = np.array([p[1][0] for w in raw for p in w[0]])
    lon = np.array([p[1][1] for w in raw for p in w[0]])
    geo_origin = {'lat': float((lat.min() + lat.max()) / 2), 'lon': float((lon.min() + lon.max()) / 2)}
    ways = []
    for nodes, hw, lanes_tag, width_tag in raw:
        xs, ys = to_map(geo_origin, np.array([p[1][0] for p in nodes]), np.array([p[1][1] for p in nodes]))
        width, lanes = _width_from_tags(hw, lanes_tag, width_tag, lane_width)
        attrs = _street_attrs(rng, world['markings']['density'], lanes=max(1, lanes), width=width)
        ways.append(([(nid, (x, y)) for (nid, _), x, y in zip(nodes, xs, ys)], attrs))
    net = Network()
    _split_ways(net, ways, lane_width)
    _densify(net)
    net.finish(world['markings']['density'], rng)
    return net, geo_origin


def geojson_network(world, rng, to_map):
    path = world['roads']['file']
    try:
        with open(path) as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        raise WorldError('%s: cannot read the GeoJSON file (%s)' % (path, e))
    feats = data.get('features', []) if isinstance(data, dict) else []
    lines = []
    for f in feats:
        geom = (f or {}).get('geometry') or {}
        props = (f or {}).get('properties') or {}
        coords = geom.get('coordinates') or []
        parts = [coords] if geom.get('type') == 'LineString' else \
            (coords if geom.get('type') == 'MultiLineString' else [])
        lanes = props.get('lanes') or props.get('lane_number') or props.get('lanes_num') or 2
        for part in parts:
            if len(part) >= 2:
                lines.append((np.asarray(part, float)[:, :2], lanes))
    if not lines:
        raise WorldError('%s: the GeoJSON file has no LineString road' % path)
    allc = np.vstack([c for c, _ in lines])
    geo_origin = {'lat': float((allc[:, 1].min() + allc[:, 1].max()) / 2),
                  'lon': float((allc[:, 0].min() + allc[:, 0].max()) / 2)}
    ways = []
    for k, (c, lanes) in enumerate(lines):
        xs, ys = to_map(geo_origin, c[:, 1], c[:, 0])
        width, nl = _width_from_tags('road', lanes, None, world['roads']['lane_width_m'])
        attrs = _street_attrs(rng, world['markings']['density'], lanes=nl, width=width)
        # Vertices shared between lines (to 1e-7 deg) become junctions.
        ways.append(([((round(a, 7), round(b, 7)), (x, y)) for (a, b), x, y in zip(c, xs, ys)], attrs))
    net = Network()
    _split_ways(net, ways, world['roads']['lane_width_m'])
    _densify(net)
    net.finish(world['markings']['density'], rng)
    return net, geo_origin


def read_trajectory(path):
    """x, y (map plane) of a KITTI 3x4 pose file (camera frame: ground = x, z) or a TUM file."""
    try:
        rows = [line.split() for line in open(path) if line.strip() and not line.startswith('#')]
        data = np.array(rows, float)
    except (OSError, ValueError) as e:
        raise WorldError('%s: cannot read the trajectory (%s)' % (path, e))
    if data.ndim != 2 or data.shape[1] not in (8, 12) or len(data) < 2:
        raise WorldError('%s: a trajectory needs KITTI rows of 12 numbers or TUM rows of 8' % path)
    if data.shape[1] == 12:
        # KITTI camera frame: x right, y down, z forward; east = x, north = z keeps it right-handed.
        return np.c_[data[:, 3], data[:, 11]]
    return data[:, 1:3]


def trajectory_network(world, rng):
    xy = read_trajectory(world['roads']['file'])
    keep = [0]
    for i in range(1, len(xy)):
        if np.hypot(*(xy[i] - xy[keep[-1]])) >= 2.0:
            keep.append(i)
    pts = xy[keep]
    if len(pts) < 2:
        raise WorldError('%s: the trajectory moves less than 2 m' % world['roads']['file'])
    net = Network()
    # One road along the trajectory, the trajectory on its right lane (a road built so
    # that the recorded car drove in it): the centre line is offset to the left.
    d = np.gradient(pts, axis=0)
    n = np.c_[-d[:, 1], d[:, 0]] / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
    attrs = _rural_attrs(rng, world['markings']['density'])
    centre = pts + n * (attrs['width'] / 4.0)
    net.add_edge(centre, **attrs)
    net.finish(world['markings']['density'], rng)
    return net


def _densify(net):
    for e in net.edges:
        e['points'] = resample(e['points'], 5.0)
