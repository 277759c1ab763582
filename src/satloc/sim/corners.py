"""Rounds the corners of a polyline into circular arcs no tighter than a given radius.

A road network's polylines (OSM ways, junction corners, recorded trajectories) have sharp
vertices; a car follows them on arcs. The polyline is first thinned (Douglas-Peucker,
0.15 m), then every vertex becomes an arc tangent to its two segments. Each arc's radius
is as large as the segments leave room for (so that a densely sampled curve keeps its own
radius) but never below `radius`; where two vertices are too close for arcs of that radius
(a junction corner on a short edge, a zigzag), they are merged first: two turns the same
way into one vertex at the crossing of their outer segments, an S-bend into its midpoint.
The result is made of straight segments and arcs of radius >= `radius`, so its curvature
is bounded by construction (not by a smoothing that merely tends to reduce it).
"""
import math

import numpy as np


class GeometryError(Exception):
    """The corners cannot be rounded; `at` is the arc length (m, along the input) where."""

    def __init__(self, message, at):
        super().__init__(message)
        self.at = float(at)


def _arc_lengths(points):
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])


def douglas_peucker(points, eps):
    """Indices of the points kept by the Douglas-Peucker simplification (distance to the
    chord's segment, so that a path returning near its start is not collapsed)."""
    keep = np.zeros(len(points), bool)
    keep[[0, -1]] = True
    stack = [(0, len(points) - 1)]
    while stack:
        a, b = stack.pop()
        if b <= a + 1:
            continue
        seg = points[b] - points[a]
        rel = points[a + 1:b] - points[a]
        l2 = float(seg @ seg)
        t = np.clip(rel @ seg / l2, 0.0, 1.0) if l2 > 1e-12 else np.zeros(len(rel))
        d = np.hypot(*(rel - t[:, None] * seg).T)
        i = int(np.argmax(d))
        if d[i] > eps:
            stack += [(a, a + 1 + i), (a + 1 + i, b)]
            keep[a + 1 + i] = True
    return np.flatnonzero(keep)


def _turns(P):
    d = np.diff(P, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    heading = np.arctan2(d[:, 1], d[:, 0])
    phi = (np.diff(heading) + math.pi) % (2 * math.pi) - math.pi
    return seg, heading, phi


def _crossing(p0, p1, q0, q1):
    """Where the line p0-p1 meets the line q0-q1 (None when parallel or behind p1)."""
    u, v = p1 - p0, q1 - q0
    den = u[0] * v[1] - u[1] * v[0]
    if abs(den) < 1e-9:
        return None
    w = q0 - p0
    t = (w[0] * v[1] - w[1] * v[0]) / den
    return p0 + t * u if t >= 1.0 - 1e-9 else None


def _merge(P, S, radius, max_turn, max_shift):
    """Merges vertices until every segment has room for the arcs of its two ends."""
    while len(P) >= 3:
        seg, _, phi = _turns(P)
        if np.max(np.abs(phi)) > max_turn:
            i = int(np.argmax(np.abs(phi)))
            raise GeometryError('a turn of %.0f deg (a near U-turn)' % math.degrees(abs(phi[i])), S[i + 1])
        need = np.r_[0.0, radius * np.tan(np.abs(phi) / 2), 0.0]
        excess = need[:-1] + need[1:] - seg
        j = int(np.argmax(excess))
        if excess[j] <= 1e-9:
            break
        if j == 0 or j == len(seg) - 1:
            # The arc would start before the path's first point (or end after its last):
            # the vertex next to that end goes, the end runs straight to the one after.
            k = 1 if j == 0 else len(P) - 2
            a, b = P[k - 1], P[k + 1]
            ab = b - a
            t = np.clip((P[k] - a) @ ab / max(float(ab @ ab), 1e-12), 0, 1)
            if np.hypot(*(a + t * ab - P[k])) > max_shift:
                raise GeometryError('no room to round a corner next to the end of the path', S[k])
            P, S = np.delete(P, k, 0), np.delete(S, k)
            continue
        a, b = j, j + 1
        pa, pb = phi[a - 1], phi[b - 1]
        x = _crossing(P[a - 1], P[a], P[b + 1], P[b]) if pa * pb > 0 else None
        if pa * pb > 0 and abs(pa + pb) > max_turn:
            raise GeometryError('two turns of %.0f deg together (a near U-turn)' % math.degrees(abs(pa + pb)), S[a])
        if x is None:
            x = 0.5 * (P[a] + P[b])
        if min(np.hypot(*(x - P[a])), np.hypot(*(x - P[b]))) > max_shift:
            raise GeometryError('no room to round two close corners', S[a])
        P = np.vstack([P[:a], x, P[b + 1:]])
        S = np.r_[S[:a], 0.5 * (S[a] + S[b]), S[b + 1:]]
    return P, S


def _tangent_lengths(seg, phi, radius, soft_dev):
    """Tangent length of each interior vertex's arc: its wish (an arc within `soft_dev` of
    the vertex) where the segments leave room, at least radius * tan(phi / 2)."""
    half = np.abs(phi) / 2
    tmin = radius * np.tan(half)
    with np.errstate(divide='ignore', invalid='ignore'):
        rwish = np.where(half > 1e-9, soft_dev / np.maximum(1.0 / np.cos(half) - 1.0, 1e-12), np.inf)
    tdes = np.clip(rwish, radius, 1e4) * np.tan(half)
    lo, want = np.r_[0.0, tmin, 0.0], np.r_[0.0, tdes - tmin, 0.0]
    extra = seg - lo[:-1] - lo[1:]
    scale = np.clip(extra / np.maximum(want[:-1] + want[1:], 1e-12), 0.0, 1.0)
    from_next = lo[:-1] + want[:-1] * scale      # vertex i's share of segment i
    from_prev = lo[1:] + want[1:] * scale        # vertex i + 1's share of segment i
    return np.minimum(from_next[1:], from_prev[:-1])


def round_corners(points, radius, soft_dev=0.3, max_turn=math.radians(150), max_shift=2.5, step=0.25):
    """The polyline with its corners rounded (points every <= `step` m on the arcs) and the
    correspondence of arc lengths (raw_s, out_s) at the ends and at each arc's middle."""
    pts = np.asarray(points, float)
    keep = np.r_[True, np.hypot(*np.diff(pts, axis=0).T) > 1e-3]
    pts = pts[keep]
    raw_s = _arc_lengths(pts)
    if len(pts) < 2:
        raise GeometryError('the path has no length', 0.0)
    idx = douglas_peucker(pts, 0.15)
    P, S = _merge(pts[idx].copy(), raw_s[idx].copy(), radius, max_turn, max_shift)
    seg, heading, phi = _turns(P)
    T = _tangent_lengths(seg, phi, radius, soft_dev) if len(P) >= 3 else np.zeros(0)
    out, mids, count = [P[:1]], [], 1
    for v in range(1, len(P) - 1):
        half = abs(phi[v - 1]) / 2
        if half < 1e-7:
            continue
        r = T[v - 1] / math.tan(half)
        u_in = np.array([math.cos(heading[v - 1]), math.sin(heading[v - 1])])
        a = P[v] - T[v - 1] * u_in
        sgn = 1.0 if phi[v - 1] > 0 else -1.0
        c = a + sgn * r * np.array([-u_in[1], u_in[0]])
        th0 = math.atan2(a[1] - c[1], a[0] - c[0])
        th = th0 + np.linspace(0.0, phi[v - 1], max(2, int(math.ceil(r * abs(phi[v - 1]) / step)) + 1))
        arc = c + r * np.c_[np.cos(th), np.sin(th)]
        mids.append((count + len(arc) // 2, S[v]))
        out.append(arc)
        count += len(arc)
    out.append(P[-1:])
    path = np.vstack(out)
    keep = np.r_[True, np.hypot(*np.diff(path, axis=0).T) > 1e-6]
    shift = np.cumsum(~keep)
    path = path[keep]
    out_s = _arc_lengths(path)
    pairs = [(0.0, 0.0)] + [(S_v, out_s[i - shift[i]]) for i, S_v in mids] + [(raw_s[-1], out_s[-1])]
    pairs = np.maximum.accumulate(np.array(pairs), axis=0)
    return path, pairs[:, 0], pairs[:, 1]
