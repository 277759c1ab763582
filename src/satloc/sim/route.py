"""The ego drive: a route along the network, a speed profile and the vehicle poses.

The car keeps the right-hand lane of the roads it follows, with a slow lateral wander;
it slows for bends, stops at some junctions, and its body pitches and rolls with the
terrain, the accelerations and suspension noise.
"""
import math

import numpy as np

from satloc.sim.config import WorldError
from satloc.sim.network import resample


def _edge_heading(points, at_start):
    d = points[min(3, len(points) - 1)] - points[0] if at_start else points[-1] - points[max(0, len(points) - 4)]
    return math.atan2(d[1], d[0])


def _oriented(edge, from_node):
    return edge['points'] if edge['u'] == from_node else edge['points'][::-1]


def choose_route(net, length, rng, urban):
    """A walk through the graph of at least `length` m with no U-turns; at junctions it
    prefers to go straight (rural) or turns at random (urban). Returns the list of
    (edge index, reversed) and the junction indices where the walk changed edge."""
    total = net.total_length()
    if total < length:
        raise WorldError('route.length_m = %.0f m is longer than the road network (%.0f m of roads)'
                         % (length, total))
    incident = {}
    for k, e in enumerate(net.edges):
        incident.setdefault(e['u'], []).append(k)
        incident.setdefault(e['v'], []).append(k)
    best = None
    for attempt in range(60):
        k = int(rng.integers(len(net.edges)))
        rev = bool(rng.random() < 0.5) and urban
        if not urban and attempt < 10:   # rural: start at the first main-road edge
            k, rev = 0, False
        walk, dist, used = [(k, rev)], 0.0, {k}
        node = net.edges[k]['u'] if rev else net.edges[k]['v']
        dist = float(np.sum(np.hypot(*np.diff(net.edges[k]['points'], axis=0).T)))
        while dist < length:
            here = _oriented(net.edges[walk[-1][0]], net.edges[walk[-1][0]]['v' if walk[-1][1] else 'u'])
            h_in = _edge_heading(here, at_start=False)
            options = [j for j in incident.get(node, []) if j != walk[-1][0]]
            if not options:
                break
            weights = []
            for j in options:
                turn = _edge_heading(_oriented(net.edges[j], node), at_start=True) - h_in
                turn = abs((turn + math.pi) % (2 * math.pi) - math.pi)
                w = 1.0 if urban else (4.0 if turn < 0.5 else 1.0)
                weights.append(w * (0.15 if j in used else 1.0) * (0.02 if turn > 2.6 else 1.0))
            weights = np.array(weights) / np.sum(weights)
            j = options[int(rng.choice(len(options), p=weights))]
            rev_j = net.edges[j]['v'] == node and net.edges[j]['u'] != node
            walk.append((j, rev_j))
            used.add(j)
            dist += float(np.sum(np.hypot(*np.diff(net.edges[j]['points'], axis=0).T)))
            node = net.edges[j]['u'] if rev_j else net.edges[j]['v']
        if best is None or dist > best[1]:
            best = (walk, dist)
        if dist >= length:
            return walk
    raise WorldError('route.length_m = %.0f m does not fit the road network: the longest drive without a '
                     'U-turn found is %.0f m (of %.0f m of roads); shorten the route' % (length, best[1], total))


def route_path(net, walk, lane_offset_sign=-1.0):
    """Centre line of the walk (resampled every 0.5 m, corners rounded) and the lane width."""
    pieces, widths = [], []
    for k, rev in walk:
        p = net.edges[k]['points'][::-1] if rev else net.edges[k]['points']
        pieces.append(p if not pieces else p[1:])
        e = net.edges[k]
        widths.append(np.full(len(pieces[-1]), e['width'] / max(1, e['lanes'])))
    centre = np.vstack(pieces)
    lane_w = np.concatenate(widths)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(centre, axis=0).T))])
    s = np.arange(0.0, cum[-1], 0.5)
    centre = np.c_[np.interp(s, cum, centre[:, 0]), np.interp(s, cum, centre[:, 1])]
    lane_w = np.interp(s, cum, lane_w)
    # Round the corners: a 6 m moving average turns a junction corner into an arc.
    kernel = np.ones(25) / 25.0
    pad = np.vstack([np.repeat(centre[:1], 12, 0), centre, np.repeat(centre[-1:], 12, 0)])
    smooth = np.c_[np.convolve(pad[:, 0], kernel, 'valid'), np.convolve(pad[:, 1], kernel, 'valid')]
    return resample(smooth, 0.5), lane_w


def heading_and_curvature(path):
    d = np.gradient(path, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    ds = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
    curvature = np.gradient(heading) / ds
    return heading, curvature


def speed_profile(s, curvature, speed, stops_at, rng, a_acc=1.2, a_dec=2.0, a_lat=1.8):
    """Speed (m/s) at arc lengths `s`: a slowly varying target within [min, max] around
    the mean, limited in bends, zero at the stop points, with bounded accelerations."""
    vmin, vmean, vmax = speed['min'] / 3.6, speed['mean'] / 3.6, speed['max'] / 3.6
    knots = np.arange(0.0, s[-1] + 200.0, 150.0)
    target = np.clip(vmean + (vmax - vmin) * 0.3 * rng.normal(size=len(knots)), vmin, vmax)
    v = np.interp(s, knots, target)
    v = np.minimum(v, np.sqrt(a_lat / np.maximum(np.abs(curvature), 1e-6)))
    v = np.maximum(v, min(vmin, 3.0))
    for stop in stops_at:
        v[np.argmin(np.abs(s - stop))] = 0.0
    ds = np.diff(s)
    for i in range(1, len(v)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * a_acc * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * a_dec * ds[i]))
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
