"""The ego drive: a route along the network that a car can drive, its speed profile and times.

The car keeps the right-hand lane of the roads it follows, with a slow lateral wander;
it slows for bends and junction turns, stops at some junctions, and its body pitches and
rolls with the terrain, the accelerations and suspension noise (builder.World._drive).

What a car can do (the world's vehicle.* keys) is obeyed by construction, and checked on
the ground truth by satloc.sim.feasibility (over 0.5 s windows):

- Route: a walk through the graph of directed roads. A junction turn sharper than
  MAX_TURN_DEG (100 deg: into a road that leaves backwards at less than 80 deg) is left out
  of the route, as is a road whose own bends cannot be rounded (a hairpin tighter than the
  car's turning circle); a slow three-point turn is never driven. Where two turns of the
  walk come so close that their arcs would leave the roads (more than 2.5 m off, e.g. two
  right angles 11 m apart), the turn between them is left out and the walk drawn again
  (at most 30 times). There are no U-turns,
  and the walk never enters a road from which the rest of the drive cannot be completed
  (a dead end, or a branch too short), because every directed road knows the longest
  drive that can start on it (infinite where it leads into a cycle of the network).
  When no drive of the asked length exists, World raises a WorldError naming the longest.
- Geometry: the centre line of the walk has its corners rounded into arcs
  (satloc.sim.corners), of radius at least min_turn_radius_m (with a 15 % margin) plus the
  largest lane offset, so that the car's path, offset into its lane and wandering, never
  turns tighter than min_turn_radius_m; this is verified on the car's path. In a sharp
  right turn (the inside one) the car gives up SWING of its lane offset and its wander,
  as a driver swings out when the corner is tighter than the turning circle; more would
  bring it too close to the oncoming traffic.
- Speed: below the knots' slowly varying target, 3/4 of the mean speed through town
  junctions (where a street with kerbs meets two others), v <= sqrt(a_lat / k) and v <= w_yaw / k
  on the car path's curvature k (its largest value within 4 m, so that a 0.5 s window
  cannot catch more), zero at the stops, and with forward and backward passes at the
  accelerations allowed; the bends at PLAN_SHARE (80 %) of the vehicle limits, the margin
  that keeps the sampled ground truth within them, and braking and accelerating at
  LONG_SHARE (60 %: 1.5 and 2.4 m/s^2 by default), as a driver who is not in a hurry.
- route.loops: while revisits are owed, the walk at a junction looks (Dijkstra over the
  directed roads, within 3 km) for the shortest way back onto a road it drove before and
  takes it (a revisit: onto a road driven before, from one that was not).
"""
import heapq
import math

import numpy as np

from satloc.sim.config import WorldError
from satloc.sim.corners import GeometryError, round_corners
from satloc.sim.network import CURB

MAX_TURN_DEG = 100.0   # sharper junction turns are left out of the route
PLAN_SHARE = 0.8       # the drive's bends are planned at this share of the vehicle's limits
LONG_SHARE = 0.6       # and its braking and accelerating at this share (a driver's comfort)
HEADING_M = 12.0       # a road's heading at a junction: over its first / last 12 m
MARGIN_M = 40.0        # the walk runs this far (and 5 %) past the route's length (cut off later)
SWING = 0.35           # share of the lane offset given up in a sharp right turn


def plan_limits(vehicle):
    """The limits the plan uses (SI units): a share of the vehicle's."""
    return {'yaw_rate': PLAN_SHARE * math.radians(vehicle['max_yaw_rate_deg_s']),
            'lat_acc': PLAN_SHARE * vehicle['max_lateral_acc_mps2'],
            'accel': LONG_SHARE * vehicle['max_accel_mps2'], 'decel': LONG_SHARE * vehicle['max_decel_mps2']}


def centre_radius(vehicle, lane_offset_max):
    """Smallest corner radius of the centre line: the car, up to `lane_offset_max` to the
    side of it, then turns no tighter than 1.15 x min_turn_radius_m."""
    return 1.15 * float(vehicle['min_turn_radius_m']) + lane_offset_max


def _length(points):
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


def _chord_heading(points, from_start):
    """Heading of a polyline leaving its first point (or reaching its last), over HEADING_M."""
    p = points if from_start else points[::-1]
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    q = np.array([np.interp(min(HEADING_M, cum[-1]), cum, p[:, 0]), np.interp(min(HEADING_M, cum[-1]), cum, p[:, 1])])
    d = (q - p[0]) if from_start else (p[0] - q)
    return math.atan2(d[1], d[0])


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


class RouteGraph:
    """Directed roads (state 2k: edge k from u to v, 2k + 1: from v to u), the turns a car
    can take between them, and the longest drive that can start on each."""

    def __init__(self, net, radius):
        self.net = net
        m = len(net.edges)
        self.length = np.repeat([_length(e['points']) for e in net.edges], 2)
        self.start = np.array([(e['u'], e['v'])[r] for e in net.edges for r in (0, 1)])
        self.end = np.array([(e['v'], e['u'])[r] for e in net.edges for r in (0, 1)])
        ok = np.zeros(2 * m, bool)
        h_out, h_in = np.zeros(2 * m), np.zeros(2 * m)
        for k, e in enumerate(net.edges):
            try:   # the road's own bends must be drivable
                round_corners(e['points'], radius)
                ok[2 * k:2 * k + 2] = True
            except GeometryError:
                pass
            for r, p in ((0, e['points']), (1, e['points'][::-1])):
                h_out[2 * k + r] = _chord_heading(p, True)
                h_in[2 * k + r] = _chord_heading(p, False)
        self.ok = ok
        leaving = {}
        for s in range(2 * m):
            if ok[s]:
                leaving.setdefault(int(self.start[s]), []).append(s)
        limit = math.radians(MAX_TURN_DEG)
        self.succ = [[] for _ in range(2 * m)]
        self.turn = [[] for _ in range(2 * m)]
        for s in range(2 * m):
            if not ok[s]:
                continue
            for t in leaving.get(int(self.end[s]), []):
                turn = abs(_wrap(h_out[t] - h_in[s]))
                if t // 2 != s // 2 and turn <= limit:
                    self.succ[s].append(t)
                    self.turn[s].append(turn)
        self.banned = set()
        self.update()

    def ban(self, s, t):
        """Leaves the turn s -> t out (its geometry failed) and recomputes the reaches."""
        self.banned.add((s, t))
        self.update()

    def options(self, s):
        return [(t, a) for t, a in zip(self.succ[s], self.turn[s]) if (s, t) not in self.banned]

    def update(self):
        """reach[s]: the longest drive starting with s. States that can drive on forever
        (they lead into a cycle) keep infinity; the others are peeled off as sinks, which
        orders them so that every successor's reach is known first."""
        n = len(self.length)
        live = [[t for t, _ in self.options(s)] for s in range(n)]
        pred = [[] for _ in range(n)]
        for s in range(n):
            for t in live[s]:
                pred[t].append(s)
        outdeg = [len(x) for x in live]
        order = [s for s in range(n) if outdeg[s] == 0]
        for s in order:   # grows while iterated
            for p in pred[s]:
                outdeg[p] -= 1
                if outdeg[p] == 0:
                    order.append(p)
        self.reach = np.full(n, np.inf)
        for s in order:
            self.reach[s] = self.length[s] + max([self.reach[t] for t in live[s]], default=0.0)
        self.reach[~self.ok] = -np.inf

    def longest(self):
        return float(np.max(self.reach)) if len(self.reach) else 0.0

    def way_back(self, s, used, remaining, budget):
        """The shortest run of states after s whose last one is on a road in `used`, entered
        within `budget` m (Dijkstra), each able to finish the drive; None if none is."""
        heap, best, prev = [(0.0, -1)], {-1: 0.0}, {}   # -1: the start, s (which may come again)
        while heap:
            d, x = heapq.heappop(heap)   # d: distance to the end of x, where its successors start
            if d > best.get(x, np.inf) or d > budget:
                continue
            for t, _ in self.options(s if x < 0 else x):
                if self.reach[t] < remaining - d:
                    continue
                if t // 2 in used:
                    path = [t, x]
                    while path[-1] != -1:
                        path.append(prev[path[-1]])
                    return path[-2::-1]
                nd = d + self.length[t]
                if nd < best.get(t, np.inf):
                    best[t], prev[t] = nd, x
                    heapq.heappush(heap, (nd, t))
        return None


class NoRoute(WorldError):
    """No drive of the length asked for starts anywhere in the route graph."""

    def __init__(self, length):
        super().__init__('no drive of %.0f m' % length)


def choose_route(graph, length, rng, urban, loops=0):
    """A walk of directed roads of at least `length` m (MARGIN_M and 5 % more where the
    network has room): no U-turns, no turn sharper than MAX_TURN_DEG, never into a road from which the
    drive cannot be completed. At junctions it prefers to go straight (rural) or turns at
    random (urban, OSM, GeoJSON). Returns (list of (edge index, reversed), revisits)."""
    total = graph.net.total_length()
    if total < length:
        raise WorldError('route.length_m = %.0f m is longer than the road network (%.0f m of roads)'
                         % (length, total))
    # Rounded corners make the drive shorter than its walk (some metres a junction turn).
    extra = MARGIN_M + 0.05 * length
    target = length + extra if graph.longest() >= length + extra else length
    starts = np.flatnonzero(graph.reach >= target)
    if not len(starts):
        raise NoRoute(length)
    s = 0 if (not urban and graph.reach[0] >= target) else int(starts[rng.integers(len(starts))])
    walk, dist, used, fresh, revisits = [s], graph.length[s], {s // 2}, True, 0
    while dist < target:
        rem = target - dist
        owed = revisits < loops
        if owed and fresh:
            back = graph.way_back(walk[-1], used, rem, min(3000.0, length - dist - 100.0))
            if back is not None:
                walk += back
                dist += float(np.sum(graph.length[back]))
                used.update(x // 2 for x in back)
                revisits, fresh = revisits + 1, False
                continue
        opts = [(t, a) for t, a in graph.options(walk[-1]) if graph.reach[t] >= rem]
        if not opts:
            break
        weights = np.array([(1.0 if urban else (4.0 if a < 0.5 else 1.0)) *
                            ((3.0 if owed else 0.15) if t // 2 in used else 1.0) for t, a in opts])
        t = opts[int(rng.choice(len(opts), p=weights / weights.sum()))][0]
        if t // 2 in used and fresh and dist <= length - 100.0:   # (one at the very end is cut off)
            revisits += 1
        fresh = t // 2 not in used
        used.add(t // 2)
        walk.append(t)
        dist += graph.length[t]
    return [(x // 2, bool(x % 2)) for x in walk], revisits


def route_path(net, walk, radius):
    """Centre line of the walk every 0.5 m, corners rounded to arcs of radius >= `radius`;
    the lane width there (smoothed over 40 m, so that a change of lane offset at a junction
    is a gentle drift), the arc length along the raw walk of each point, and the raw arc
    length of each junction the walk passes."""
    pieces, widths, junctions = [], [], []
    for k, rev in walk:
        e = net.edges[k]
        p = e['points'][::-1] if rev else e['points']
        pieces.append(p if not pieces else p[1:])
        widths.append(np.full(len(pieces[-1]), e['width'] / max(1, e['lanes'])))
        junctions.append(junctions[-1] + _length(p) if junctions else _length(p))
    raw = np.vstack(pieces)
    raw_w = np.concatenate(widths)
    raw_cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(raw, axis=0).T))])
    path, map_raw, map_out = round_corners(raw, radius)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    s = np.arange(0.0, cum[-1], 0.5)
    centre = np.c_[np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])]
    raw_s = np.interp(s, map_out, map_raw)
    lane_w = _smooth(np.interp(raw_s, raw_cum, raw_w), 40)
    return centre, lane_w, raw_s, np.array(junctions[:-1])


def lane_path(centre, offset):
    """The car's path: `offset` m to the right of the centre line, resampled every 0.5 m
    of its own length; also the car's arc length at each centre point."""
    h, _ = heading_and_curvature(centre)
    ego = centre + np.c_[np.sin(h), -np.cos(h)] * offset[:, None]
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ego, axis=0).T))])
    s = np.arange(0.0, cum[-1], 0.5)
    return np.c_[np.interp(s, cum, ego[:, 0]), np.interp(s, cum, ego[:, 1])], cum


def _wander(rng, n, sigma):
    """Lateral wander: AR(1) noise smoothed over 20 m, so that it bends the path by a few
    centimetres over tens of metres as a driver does, not from step to step; within
    +-2 sigma (the lane offset the corner radius allows for)."""
    raw = smooth_noise(rng, n + 80, 1.0, 0.99)
    wander = np.convolve(raw, np.ones(40) / 40.0, 'same')[40:40 + n]
    return np.clip(wander * sigma / max(float(np.std(wander)), 1e-9), -2 * sigma, 2 * sigma)


def _smooth(x, half):
    """Triangular moving average over 2 x `half` samples (ends held)."""
    for _ in range(2):
        pad = np.r_[np.full(half, x[0]), x, np.full(half, x[-1])]
        x = np.convolve(pad, np.ones(half + 1) / (half + 1.0), 'same')[half:-half]
    return x


def _lane_offset(centre, lane_w, wander, radius):
    """The car's offset to the right of the centre line: half a lane plus the wander, but
    in a sharp right turn (the inside one) the car swings out towards the centre line, as
    a driver does when the corner is tighter than the car's turning circle (else the
    corner's arc cuts the kerb), and stops wandering (it keeps clear of the oncoming
    lane). Eased over about 20 m, so that the swing itself adds little curvature."""
    _, k = heading_and_curvature(centre)
    sharp = (k < -0.5 / radius).astype(float)
    sharp = np.max(np.lib.stride_tricks.sliding_window_view(np.r_[np.zeros(10), sharp, np.zeros(10)], 21), axis=1)
    swing = np.clip(_smooth(sharp, 20), 0.0, 1.0)
    return lane_w / 2.0 * (1.0 - SWING * swing) + wander * (1.0 - swing)


def plan_drive(net, world, rng):
    """The whole plan: walk, centre line, the car's path (every 0.5 m of its own length),
    heading, curvature, speed and stops (a dict). A WorldError when no drive of the length
    asked for can be made, naming the longest one that was made."""
    veh = world['vehicle']
    lane_max = max(e['width'] / max(1, e['lanes']) for e in net.edges)
    radius = centre_radius(veh, lane_max / 2.0 + 2.0 * float(veh['lateral_wander_m']))
    graph = RouteGraph(net, radius)
    length = float(world['route']['length_m'])
    try:
        return _plan(net, world, graph, radius, length, int(world['route']['loops']), rng)
    except NoRoute:
        pass
    # The graph's longest drive may still hold a walk whose corners fail (it then learns
    # that turn and shrinks): the drive named is one that was actually planned.
    longest = 0
    for _ in range(20):
        longest = math.floor(max(0.0, graph.longest()))
        try:
            _plan(net, world, graph, radius, float(longest), 0, np.random.default_rng(0), attempts=5)
            break
        except WorldError:
            continue
    raise WorldError('route.length_m = %.0f m does not fit the road network: the longest drive a car can make '
                     '(no U-turn, no dead end, no turn sharper than %.0f deg) is %d m (of %.0f m of roads); '
                     'shorten the route' % (length, MAX_TURN_DEG, longest, net.total_length()))


def _plan(net, world, graph, radius, length, loops, rng, attempts=30):
    """plan_drive's plan of a drive of `length` m; a walk whose geometry fails (two corners
    that together make a near U-turn, or leave the roads) has the turn responsible left out
    of `graph`, and is drawn again."""
    veh, rt = world['vehicle'], world['route']
    urban = world['roads']['procedural']['style'] == 'urban' or world['roads']['source'] in ('osm', 'geojson')
    sigma = float(veh['lateral_wander_m'])
    failure = 'no attempt'
    for _ in range(attempts):
        walk, revisits = choose_route(graph, length, rng, urban, loops)
        states = [2 * k + int(r) for k, r in walk]
        ends = np.cumsum(graph.length[states])[:-1]
        if revisits < loops:
            failure = ('route.loops = %d: the route came back onto roads it drove before only %d time(s) on this '
                       'network; lower route.loops or use a network with cycles' % (loops, revisits))
            continue
        try:
            centre, lane_w, raw_s, _ = route_path(net, walk, radius)
            offset = _lane_offset(centre, lane_w, _wander(rng, len(centre), sigma), radius)
            ego, ego_at_centre = lane_path(centre, offset)
            n = min(len(ego), int(length / 0.5) + 1)
            ego = ego[:n]
            heading, curvature = heading_and_curvature(ego)
            worst = int(np.argmax(np.abs(curvature)))
            if abs(curvature[worst]) > 1.0 / float(veh['min_turn_radius_m']):
                at = np.interp(np.interp(worst * 0.5, ego_at_centre, np.arange(len(centre)) * 0.5),
                               np.arange(len(centre)) * 0.5, raw_s)
                raise GeometryError('the lane turns with a radius of %.1f m' % (1 / abs(curvature[worst])), at)
        except GeometryError as e:
            failure = 'the route cannot be driven by a car: %s, %.0f m along it' % (e, e.at)
            if not len(ends):
                break
            b = int(np.argmin(np.abs(ends - e.at)))
            graph.ban(states[b], states[b + 1])
            continue
        s = np.arange(n) * 0.5
        centre_s = np.arange(len(centre)) * 0.5
        stops, town = [], []
        for (k, rev), end, nxt in zip(walk[:-1], ends, walk[1:]):
            node = net.edges[k]['u'] if rev else net.edges[k]['v']
            at = np.interp(np.interp(end - 8.0, raw_s, centre_s), centre_s, ego_at_centre)
            if net.degree(node) >= 3 and CURB in (net.edges[k]['side'], net.edges[nxt[0]]['side']):
                town.append(float(np.interp(np.interp(end, raw_s, centre_s), centre_s, ego_at_centre)))
            if 0.0 < at < s[-1] and net.degree(node) >= 3 and rng.random() < rt['stops']:
                stops.append(float(at))
        v = speed_profile(s, curvature, rt['speed_kph'], stops, rng, plan_limits(veh), town)
        last = min(len(centre), int(np.searchsorted(ego_at_centre, s[-1])) + 2)
        return {'walk': walk, 'revisits': revisits, 'centre': centre[:last], 'lane_w': lane_w[:last],
                'ego_at_centre': ego_at_centre[:last], 's': s, 'ego': ego, 'heading': heading,
                'curvature': curvature, 'speed': v, 'stops': stops,
                'stop_index': [int(np.argmin(np.abs(s - st))) for st in stops]}
    raise WorldError(failure)


def heading_and_curvature(path):
    d = np.gradient(path, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    ds = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
    curvature = np.gradient(heading) / ds
    return heading, curvature


def speed_profile(s, curvature, speed, stops_at, rng, limits, junctions=()):
    """Speed (m/s) at arc lengths `s` (every 0.5 m): a slowly varying target within
    [min, max] around the mean, limited in bends by the lateral acceleration and yaw
    rate allowed, at most 3/4 of the mean (or the minimum) within 6 m of the town
    `junctions` the car drives through, zero at the stop points, with bounded
    accelerations."""
    vmin, vmean, vmax = speed['min'] / 3.6, speed['mean'] / 3.6, speed['max'] / 3.6
    knots = np.arange(0.0, s[-1] + 200.0, 150.0)
    target = np.clip(vmean + (vmax - vmin) * 0.3 * rng.normal(size=len(knots)), vmin, vmax)
    v = np.interp(s, knots, target)
    # The largest curvature within 4 m, so that a frame step (up to 2 m at these speeds),
    # which blends the profile points it spans, is never faster than one of them allows.
    k = np.abs(curvature)
    pad = np.r_[np.zeros(8), k, np.zeros(8)]
    k = np.max(np.lib.stride_tricks.sliding_window_view(pad, 17), axis=1)
    k = np.maximum(k, 1e-6)
    v = np.minimum(v, np.minimum(np.sqrt(limits['lat_acc'] / k), limits['yaw_rate'] / k))
    for j in junctions:
        near = np.abs(s - j) < 6.0
        v[near] = np.minimum(v[near], max(vmin, 0.75 * vmean))
    for stop in stops_at:
        v[np.argmin(np.abs(s - stop))] = 0.0
    ds = np.diff(s)
    for i in range(1, len(v)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * limits['accel'] * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * limits['decel'] * ds[i]))
    return v


def sample_times(s, v, rate, dwell, stop_index):
    """Arc length of the car at t = k / rate; the car waits `dwell` s at each stop.

    Between two profile points the acceleration is constant, so the speed is continuous
    in time (a piecewise-linear s(t) would brake from walking pace to zero in one frame).
    """
    v0, v1, ds = v[:-1], v[1:], np.diff(s)
    vsum = np.maximum(v0 + v1, 0.1)
    dur = 2.0 * ds / vsum
    acc = (v1 - v0) / dur
    start_t = np.concatenate([[0.0], np.cumsum(dur)])
    # A stop at profile point i: every later segment starts `dwell` seconds later.
    wait = np.zeros(len(s))
    for i in {int(i) for i in stop_index if 0 < i < len(s)}:
        wait[i:] += dwell
    start_t = start_t + wait
    times = np.arange(0.0, start_t[-1], 1.0 / rate)
    seg = np.clip(np.searchsorted(start_t, times, side='right') - 1, 0, len(ds) - 1)
    tau = np.clip(times - start_t[seg], 0.0, dur[seg])   # 0 while waiting at a stop
    arc = s[seg] + (v0[seg] + 0.5 * acc[seg] * tau) * tau
    return times, np.minimum(arc, s[seg + 1])


def smooth_noise(rng, n, sigma, corr):
    """AR(1) noise of standard deviation `sigma` and correlation `corr` per step."""
    out = np.zeros(n)
    x = rng.normal(0, sigma)
    for i in range(n):
        x = corr * x + math.sqrt(1 - corr * corr) * rng.normal(0, sigma)
        out[i] = x
    return out
