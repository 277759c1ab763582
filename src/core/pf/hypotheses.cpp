#include "satloc/pf/hypotheses.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>
#include <unordered_map>

#include "satloc/pf/resampling.h"

namespace satloc::pf {
namespace {

constexpr double kPi = 3.14159265358979323846;

int64_t cellKey(int64_t bx, int64_t by, int64_t bt) {
  return (bx & 0x1FFFFF) | ((by & 0x1FFFFF) << 21) | ((bt & 0xFFFF) << 42);
}

int findRoot(std::vector<int>* parent, int i) {
  std::vector<int>& p = *parent;
  while (p[i] != i) i = p[i] = p[p[i]];
  return i;
}

// The children counts: each of the kept hypotheses (shares given) gets `floor`, the rest of
// `count` goes by share, rounded by the largest remainders so the counts sum to `count`.
std::vector<std::size_t> childCounts(const std::vector<double>& shares, std::size_t count, std::size_t floor) {
  const std::size_t k = shares.size();
  const double total = std::accumulate(shares.begin(), shares.end(), 0.0);
  const std::size_t rest = count - k * floor;
  std::vector<std::size_t> n(k, floor);
  std::vector<std::pair<double, std::size_t>> remainders(k);
  std::size_t given = 0;
  for (std::size_t j = 0; j < k; ++j) {
    const double exact = static_cast<double>(rest) * shares[j] / total;
    const std::size_t whole = static_cast<std::size_t>(std::floor(exact));
    n[j] += whole;
    given += whole;
    remainders[j] = {exact - static_cast<double>(whole), j};
  }
  std::sort(remainders.begin(), remainders.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (std::size_t j = 0; given < rest; ++j, ++given) ++n[remainders[j % k].second];
  return n;
}

}  // namespace

void validate(const HypothesisParams& p) {
  const auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("pf parameter ") + what);
  };
  require(p.cell_m > 0.0 && p.cell_rad > 0.0, "hypotheses.cell_m and cell_rad must be > 0");
  require(p.min_particles >= 1, "hypotheses.min_particles must be >= 1");
  require(p.min_share >= 0.0 && p.min_share <= 1.0, "hypotheses.min_share must be in [0, 1]");
  require(p.max_hypotheses >= 1, "hypotheses.max_hypotheses must be >= 1");
}

std::vector<int32_t> labelHypotheses(const Particles& P, double cell_m, double cell_rad, int* count) {
  const std::size_t n = P.size();
  const int64_t n_theta = std::max<int64_t>(1, static_cast<int64_t>(std::lround(2.0 * kPi / cell_rad)));
  std::unordered_map<int64_t, int> cells;
  cells.reserve(n);
  std::vector<int> cell_of(n);
  std::vector<std::array<int64_t, 3>> coords;
  for (std::size_t i = 0; i < n; ++i) {
    const int64_t bx = static_cast<int64_t>(std::floor(P.x[i] / cell_m));
    const int64_t by = static_cast<int64_t>(std::floor(P.y[i] / cell_m));
    int64_t bt = static_cast<int64_t>(std::floor((P.theta[i] + kPi) / (2.0 * kPi) * static_cast<double>(n_theta)));
    bt = ((bt % n_theta) + n_theta) % n_theta;
    const auto it = cells.emplace(cellKey(bx, by, bt), static_cast<int>(coords.size()));
    if (it.second) coords.push_back({bx, by, bt});
    cell_of[i] = it.first->second;
  }
  std::vector<int> parent(coords.size());
  std::iota(parent.begin(), parent.end(), 0);
  for (std::size_t c = 0; c < coords.size(); ++c) {
    const auto& [bx, by, bt] = coords[c];
    // The 13 neighbours "after" this cell suffice: the others link to it from their side.
    for (int dt = 0; dt <= 1; ++dt) {
      for (int dy = dt ? -1 : 0; dy <= 1; ++dy) {
        for (int dx = (dt || dy) ? -1 : 1; dx <= 1; ++dx) {
          const auto it = cells.find(cellKey(bx + dx, by + dy, (bt + dt) % n_theta));
          if (it == cells.end()) continue;
          const int a = findRoot(&parent, static_cast<int>(c)), b = findRoot(&parent, it->second);
          if (a != b) parent[std::max(a, b)] = std::min(a, b);
        }
      }
    }
  }
  std::vector<int> label_of_root(coords.size(), -1);
  int labels = 0;
  std::vector<int32_t> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    const int root = findRoot(&parent, cell_of[i]);
    if (label_of_root[root] < 0) label_of_root[root] = labels++;
    out[i] = label_of_root[root];
  }
  if (count) *count = labels;
  return out;
}

HypothesisResample resampleHypotheses(const Particles& P, const std::vector<double>& w, std::size_t count,
                                      const HypothesisParams& params, std::mt19937_64& rng) {
  HypothesisResample out;
  if (P.size() == 0 || count == 0) return out;
  int k_all = 0;
  const std::vector<int32_t> label = labelHypotheses(P, params.cell_m, params.cell_rad, &k_all);
  std::vector<double> share(k_all, 0.0);
  std::vector<std::vector<int32_t>> members(k_all);
  for (std::size_t i = 0; i < P.size(); ++i) {
    share[label[i]] += w[i];
    members[label[i]].push_back(static_cast<int32_t>(i));
  }
  std::vector<int> order(k_all);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return share[a] > share[b]; });
  std::vector<int> kept;
  const double top = share[order[0]];
  const std::size_t max_kept = std::min<std::size_t>(static_cast<std::size_t>(params.max_hypotheses), count);
  for (int h : order) {
    if (kept.size() >= max_kept || share[h] < params.min_share * top || share[h] <= 0.0) break;
    kept.push_back(h);
  }
  std::vector<double> kept_share(kept.size());
  for (std::size_t j = 0; j < kept.size(); ++j) kept_share[j] = share[kept[j]];
  const double total = std::accumulate(kept_share.begin(), kept_share.end(), 0.0);
  const std::size_t floor = std::min<std::size_t>(static_cast<std::size_t>(params.min_particles), count / kept.size());
  const std::vector<std::size_t> n = childCounts(kept_share, count, floor);
  out.parents.reserve(count);
  out.log_weight.reserve(count);
  for (std::size_t j = 0; j < kept.size(); ++j) {
    const std::vector<int32_t>& m = members[kept[j]];
    std::vector<double> mw(m.size());
    for (std::size_t q = 0; q < m.size(); ++q) mw[q] = w[m[q]];
    const double lw = std::log(kept_share[j] / total / static_cast<double>(n[j]));
    for (int32_t q : lowVarianceResample(mw, n[j], rng)) {
      out.parents.push_back(m[q]);
      out.log_weight.push_back(lw);
    }
  }
  out.hypotheses = static_cast<int>(kept.size());
  return out;
}

}  // namespace satloc::pf
