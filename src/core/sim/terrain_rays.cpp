#include "satloc/sim/terrain_rays.h"

#include <algorithm>
#include <cmath>

namespace satloc::sim {

using Eigen::Vector3d;

TerrainHit terrain_hit(const Terrain& terrain, const Vector3d& o, const Vector3d& d, double t_max, double t_guess,
                       double tolerance) {
  TerrainHit h;
  if (terrain.flat()) {
    if (d.z() >= -1e-12) return h;
    h.t = -o.z() / d.z();
    h.hit = h.t > 0.0 && h.t < t_max;
    return h;
  }
  if (d.z() >= -1e-9) return h;  // an upward ray passes over gentle hills
  double tt = t_guess;
  if (!(tt > 0.0)) {
    Eigen::Vector2d g0;
    tt = (terrain.height_gradient(o.x(), o.y(), &g0) - o.z()) / d.z();
  }
  for (int it = 0; it < 12; ++it) {
    const Vector3d p = o + tt * d;
    const double f = p.z() - terrain.height_gradient(p.x(), p.y(), &h.g);
    if (std::abs(f) < tolerance) {
      h.t = tt;
      h.hit = tt < t_max;
      return h;
    }
    const double df = d.z() - h.g.dot(d.head<2>());
    if (df > -1e-9) return h;
    const double step = f / df;
    tt -= step;
    if (tt <= 0.0 || tt > 4.0 * t_max) return h;
    // After a step this small the next one would be below 1e-9 m (Newton's error goes
    // with the step squared times the hills' small curvature): accept without another
    // evaluation; the gradient, for the normal, is that of a point 0.1 mm away.
    if (std::abs(step) < 1e-4) {
      h.t = tt;
      h.hit = tt < t_max;
      return h;
    }
  }
  return h;
}

namespace {

/// The next Newton start along a chain of rays from the hits of the previous two:
/// 1/t extrapolated linearly (exact on a plane, where 1/t is linear in the direction).
struct Guess {
  double t1 = -1.0, t2 = -1.0;
  double next() const {
    if (!(t1 > 0.0)) return -1.0;
    if (!(t2 > 0.0)) return t1;
    const double s = 2.0 / t1 - 1.0 / t2;
    return s > 0.0 ? 1.0 / s : t1;
  }
  void push(const TerrainHit& h) {
    t2 = t1;
    t1 = h.hit ? h.t : -1.0;
  }
};

/// The Lagrange polynomial through (x[k], y[k]), k < m, at x0.
double lagrange(const double* x, const double* y, int m, double x0) {
  double sum = 0.0;
  for (int k = 0; k < m; ++k) {
    double w = 1.0;
    for (int j = 0; j < m; ++j)
      if (j != k) w *= (x0 - x[j]) / (x[k] - x[j]);
    sum += w * y[k];
  }
  return sum;
}

/// The Lagrange weights of the usual span for 1/t (nodes at -2, -1, 0 and 1 spans, the
/// span from 0 to 1) and for the gradient (0, 1/2 and 1 span), at each ray of the span.
struct SpanWeights {
  double cubic[kTerrainSpan][4];
  double quadratic[kTerrainSpan][3];
  SpanWeights() {
    const double x[4] = {-2.0 * kTerrainSpan, -kTerrainSpan, 0.0, kTerrainSpan};
    const double q[3] = {0.0, kTerrainSpan / 2, kTerrainSpan};
    for (int i = 1; i < kTerrainSpan; ++i) {
      for (int k = 0; k < 4; ++k) {
        double e[4] = {0.0, 0.0, 0.0, 0.0};
        e[k] = 1.0;
        cubic[i][k] = lagrange(x, e, 4, i);
      }
      for (int k = 0; k < 3; ++k) {
        double e[3] = {0.0, 0.0, 0.0};
        e[k] = 1.0;
        quadratic[i][k] = lagrange(q, e, 3, i);
      }
    }
  }
};
const SpanWeights kSpanWeights;

/// Whether the ray meets the surface at its hit `h` at an angle whose sine exceeds 0.05
/// (rays that graze the hills may pass a crest between two hits).
bool steep(const Vector3d& d, const TerrainHit& h) {
  if (!h.hit) return false;
  const double sink = h.g.x() * d.x() + h.g.y() * d.y() - d.z();  // -(-g, 1) . d
  return sink * sink > 0.0025 * d.squaredNorm() * (1.0 + h.g.squaredNorm());
}

/// The hits to 1e-9 m at the ends of the spans so far (the last kNodes of them).
struct Nodes {
  static constexpr int kNodes = 3;
  int index[kNodes] = {-1, -1, -1};  ///< oldest first; -1: none
  TerrainHit hit[kNodes];
  void push(int i, const TerrainHit& h) {
    for (int k = 0; k + 1 < kNodes; ++k) index[k] = index[k + 1], hit[k] = hit[k + 1];
    index[kNodes - 1] = i, hit[kNodes - 1] = h;
  }
};

/// Interpolates the rays strictly between the last node a and the ray b (its hit `hb`):
/// 1/t cubic through the last three nodes that hit and b, the gradient quadratic through
/// a, the middle and b. False, with nothing written, when the interpolated point at the
/// middle is not within half Newton's tolerance of the surface.
bool interpolate_span(const Terrain& terrain, const Vector3d& o, const Vector3d* d, double t_max, const Nodes& nodes,
                      int b, const TerrainHit& hb, TerrainHit* out) {
  const int a = nodes.index[Nodes::kNodes - 1];
  double x[4], s[4];
  int m = 0;
  for (int k = 0; k < Nodes::kNodes; ++k) {
    if (nodes.index[k] < 0 || !nodes.hit[k].hit) continue;
    x[m] = nodes.index[k], s[m++] = 1.0 / nodes.hit[k].t;
  }
  x[m] = b, s[m++] = 1.0 / hb.t;
  const int mid = (a + b) / 2;
  const bool usual = m == 4 && x[0] == a - 2 * kTerrainSpan && x[1] == a - kTerrainSpan && b - a == kTerrainSpan;
  auto t_at = [&](int i) {
    if (!usual) return 1.0 / lagrange(x, s, m, i);
    const double* w = kSpanWeights.cubic[i - a];
    return 1.0 / (w[0] * s[0] + w[1] * s[1] + w[2] * s[2] + w[3] * s[3]);
  };
  const double tm = t_at(mid);
  if (!(tm > 0.0 && tm < t_max) || d[mid].z() >= -1e-9) return false;
  const Vector3d p = o + tm * d[mid];
  Eigen::Vector2d gm;
  // The error polynomial's largest value in the span is within about 1.5 times its value
  // at the middle.
  if (std::abs(p.z() - terrain.height_gradient(p.x(), p.y(), &gm)) >= 5e-7) return false;
  const Eigen::Vector2d &ga = nodes.hit[Nodes::kNodes - 1].g, &gb = hb.g;
  const double gx[3] = {static_cast<double>(a), static_cast<double>(mid), static_cast<double>(b)};
  const double g0[3] = {ga.x(), gm.x(), gb.x()}, g1[3] = {ga.y(), gm.y(), gb.y()};
  for (int i = a + 1; i < b; ++i) {
    TerrainHit& h = out[i];
    h.t = i == mid ? tm : t_at(i);
    h.hit = h.t > 0.0 && h.t < t_max && d[i].z() < -1e-9;
    if (i == mid) {
      h.g = gm;
    } else if (usual) {
      const double* w = kSpanWeights.quadratic[i - a];
      h.g = Eigen::Vector2d(w[0] * g0[0] + w[1] * g0[1] + w[2] * g0[2], w[0] * g1[0] + w[1] * g1[1] + w[2] * g1[2]);
    } else {
      h.g = Eigen::Vector2d(lagrange(gx, g0, 3, i), lagrange(gx, g1, 3, i));
    }
  }
  return true;
}

}  // namespace

void terrain_hits_along(const Terrain& terrain, const Vector3d& o, int n, const Vector3d* d, double t_max,
                        TerrainHit* out) {
  if (n <= 0) return;
  if (terrain.flat()) {
    for (int i = 0; i < n; ++i) out[i] = terrain_hit(terrain, o, d[i], t_max, -1.0);
    return;
  }
  // Span by span: the ray at the span's end from the hits of the two rays before the
  // span (1/t extrapolated), to 1e-9 m (a Newton step more, mostly) so that the
  // interpolation from it is as exact; when the span cannot be interpolated, its rays
  // ray by ray from the hits before each (what the rays near the horizon, across a
  // crest or off the ground need), as the renderer did for every ray before.
  Nodes nodes;
  out[0] = terrain_hit(terrain, o, d[0], t_max, -1.0, 1e-9);
  nodes.push(0, out[0]);
  Guess chain;
  chain.push(out[0]);
  for (int a = 0; a + 1 < n;) {
    const int b = std::min(a + kTerrainSpan, n - 1);
    bool done = false;
    if (b - a >= 2 && a > 0 && out[a - 1].hit && steep(d[a], out[a])) {
      const double s = 1.0 / out[a].t + (1.0 / out[a].t - 1.0 / out[a - 1].t) * (b - a);
      const TerrainHit hb = terrain_hit(terrain, o, d[b], t_max, s > 0.0 ? 1.0 / s : out[a].t, 1e-9);
      if (steep(d[b], hb) && interpolate_span(terrain, o, d, t_max, nodes, b, hb, out)) {
        out[b] = hb;
        done = true;
      }
    }
    if (!done) {
      for (int i = a + 1; i <= b; ++i) {
        out[i] = terrain_hit(terrain, o, d[i], t_max, chain.next());
        chain.push(out[i]);
      }
      if (out[b].hit) out[b] = terrain_hit(terrain, o, d[b], t_max, out[b].t, 1e-9);  // the node to 1e-9 m
    }
    nodes.push(b, out[b]);
    chain = Guess();
    chain.push(out[b - 1]);
    chain.push(out[b]);
    a = b;
  }
}

}  // namespace satloc::sim
