// Known answers of the coarse-to-fine SGM with per-pixel intervals (satloc/stereo/bounded_sgm.h):
// each stage on inputs small enough to reason about by hand, the vector kernels against the
// scalar reference bit for bit, and the whole matcher on synthetic pairs of known disparity.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "satloc/stereo/bounded_sgm.h"
#include "satloc/stereo/mr_sgbm.h"
#include "../../src/core/stereo/sgm_kernels.h"
#include "../../src/core/stereo/sgm_stages.h"
#include "test_stereo_util.h"

using namespace satloc::stereo;
using namespace stereo_test;

namespace {

StereoParams tsgm(int levels) {
  StereoParams p = fullFrame(levels);
  p.mode = SgbmMode::kBounded;
  p.threads = 1;
  return p;
}

// Intervals of random widths (multiples of 16) and positions inside `range`.
SearchIntervals randomIntervals(int rows, int cols, int range, uint64_t seed) {
  cv::RNG rng(seed);
  SearchIntervals s = SearchIntervals::full(rows, cols, range);
  for (size_t i = 0; i < s.lo.size(); ++i) {
    const int w = 16 * (1 + rng.uniform(0, range / 16));
    s.width[i] = static_cast<int16_t>(w);
    s.lo[i] = static_cast<int16_t>(rng.uniform(0, range - w + 1));
  }
  s.index();
  return s;
}

// 16-wide intervals that drift by -1, 0 or +1 px from pixel to pixel and row to row, as at
// full resolution, with now and then a jump or a 32-wide one.
SearchIntervals driftingIntervals(int rows, int cols, int range, uint64_t seed) {
  cv::RNG rng(seed);
  SearchIntervals s = SearchIntervals::full(rows, cols, range);
  for (int y = 0; y < rows; ++y) {
    int lo = rng.uniform(0, range - 15);
    for (int x = 0; x < cols; ++x) {
      const int r = rng.uniform(0, 20);
      lo = r == 0 ? rng.uniform(0, range - 15) : lo + rng.uniform(-1, 2);
      const int w = r == 1 ? 32 : 16;
      const size_t i = static_cast<size_t>(y) * cols + x;
      s.width[i] = static_cast<int16_t>(w);
      s.lo[i] = static_cast<int16_t>(std::clamp(lo, 0, range - w));
    }
  }
  s.index();
  return s;
}

// A cost of 0 to 24 census bits for every entry of the intervals.
std::vector<uint8_t> randomCosts(const SearchIntervals& s, uint64_t seed) {
  std::vector<uint8_t> costs(static_cast<size_t>(s.total()));
  cv::RNG rng(seed);
  for (auto& c : costs) c = static_cast<uint8_t>(rng.uniform(0, 25));
  return costs;
}

// SGM's sums by the definition, path by path over absolute disparities, an entry outside a
// pixel's interval infinite; each path starts from a virtual pixel of zero costs.
std::vector<int> definitionSums(const std::vector<uint8_t>& costs, const SearchIntervals& s, const SgmPenalties& pen) {
  const int kInf = 1 << 20, range = s.range;
  std::vector<int> total(static_cast<size_t>(s.total()), 0);
  std::vector<std::pair<int, int>> dirs{{0, 1}, {0, -1}, {1, 0}, {-1, 0}};  // (dy, dx)
  if (pen.paths == 8) dirs.insert(dirs.end(), {{1, 1}, {1, -1}, {-1, 1}, {-1, -1}});
  for (const auto& [dy, dx] : dirs) {
    std::vector<int> l(static_cast<size_t>(s.rows) * s.cols * range, kInf);
    for (int i = 0; i < s.rows; ++i) {
      const int y = dy >= 0 ? i : s.rows - 1 - i;
      for (int j = 0; j < s.cols; ++j) {
        const int x = dx >= 0 ? j : s.cols - 1 - j, qy = y - dy, qx = x - dx;
        const bool start = qy < 0 || qy >= s.rows || qx < 0 || qx >= s.cols;
        auto prev = [&](int d) {
          if (d < 0 || d >= range) return kInf;
          return start ? 0 : l[(static_cast<size_t>(qy) * s.cols + qx) * range + d];
        };
        int m = kInf;
        for (int d = 0; d < range; ++d) m = std::min(m, prev(d));
        const size_t p = static_cast<size_t>(y) * s.cols + x;
        for (int k = 0; k < s.width[p]; ++k) {
          const int d = s.lo[p] + k;
          const int best = std::min({prev(d), std::min(prev(d - 1), prev(d + 1)) + pen.p1, m + pen.p2});
          const int value = costs[static_cast<size_t>(s.start[p] + k)] + best - m;
          l[p * range + d] = value;
          total[static_cast<size_t>(s.start[p] + k)] += value;
        }
      }
    }
  }
  return total;
}

}  // namespace

TEST(SearchIntervals, FullAndBandsIndexTheirCosts) {
  const SearchIntervals s = SearchIntervals::full(3, 4, 32);
  EXPECT_EQ(s.total(), 3 * 4 * 32);
  EXPECT_EQ(s.start[5], 5 * 32);
  const SearchIntervals b = s.band(1, 3);
  EXPECT_EQ(b.rows, 2);
  EXPECT_EQ(b.total(), 2 * 4 * 32);
  EXPECT_EQ(b.start[0], 0);
}

TEST(SearchIntervals, FollowTwiceTheCoarseDisparityAndSearchAllNearAHole) {
  cv::Mat coarse(10, 10, CV_32F, cv::Scalar(10.0f));
  coarse.at<float>(9, 9) = -1.0f;  // a hole in a corner
  const SearchIntervals s = intervalsFromCoarser(coarse, {20, 20}, 64, 16, 2);
  ASSERT_EQ(s.rows, 20);
  // Far from the hole: 16 px centred on 2 x 10 = 20 (the margins 18..22 inside).
  const size_t p = 2 * 20 + 3;
  EXPECT_EQ(s.width[p], 16);
  EXPECT_LE(s.lo[p], 18);
  EXPECT_GE(s.lo[p] + s.width[p] - 1, 22);
  // Within two coarse pixels of the hole: the whole range.
  const size_t q = 19 * 20 + 19, r = 15 * 20 + 15;
  EXPECT_EQ(s.lo[q], 0);
  EXPECT_EQ(s.width[q], 64);
  EXPECT_EQ(s.width[r], 64);
  // A depth edge in the neighbourhood widens the interval to cover both sides.
  cv::Mat edge(10, 10, CV_32F, cv::Scalar(4.0f));
  edge.colRange(5, 10).setTo(20.0f);
  const SearchIntervals e = intervalsFromCoarser(edge, {20, 20}, 64, 16, 2);
  const size_t at = 10 * 20 + 10;  // coarse column 5: both 4 and 20 within two columns
  EXPECT_LE(e.lo[at], 8 - 2);
  EXPECT_GE(e.lo[at] + e.width[at] - 1, 40 + 2);
  EXPECT_EQ(e.width[at] % 16, 0);
}

TEST(Census, SetsABitForEachDarkerNeighbour) {
  cv::Mat flat(9, 11, CV_8U, cv::Scalar(100));
  EXPECT_EQ(cv::countNonZero(censusTransform(flat)), 0);
  cv::Mat peak = flat.clone();
  peak.at<uint8_t>(4, 5) = 200;
  const cv::Mat c = censusTransform(peak);
  EXPECT_EQ(c.at<int32_t>(4, 5), (1 << 24) - 1);  // all 24 neighbours darker
  EXPECT_EQ(c.at<int32_t>(4, 7), 0);  // a neighbour that sees the peak: brighter, no bit
}

TEST(MatchingCosts, AreZeroAtTheTrueShift) {
  const Pair pair = renderPlane({96, 24}, 7.0, 0.0, 0.0, 3);
  const cv::Mat cl = censusTransform(pair.left), cr = censusTransform(pair.right);
  const SearchIntervals s = SearchIntervals::full(pair.left.rows, pair.left.cols, 16);
  std::vector<uint8_t> costs, reference;
  matchingCosts(cl, cr, 0, s, &costs);
  matchingCosts(cl, cr, 0, s, &reference, true);
  EXPECT_EQ(costs, reference);
  int zero_at_7 = 0, n = 0;
  for (int y = 4; y < 20; ++y)
    for (int x = 30; x < 90; ++x, ++n) {
      const uint8_t* c = costs.data() + s.start[static_cast<size_t>(y) * s.cols + x];
      zero_at_7 += c[7] <= 2 && *std::min_element(c, c + 16) == c[7];
    }
  EXPECT_GT(zero_at_7, 0.95 * n);
}

TEST(AggregateCosts, OnePixelSumsItsCostOverEveryPath) {
  // Every path starts at the pixel itself: L = C, so the sum is paths x C.
  SearchIntervals s = SearchIntervals::full(1, 1, 16);
  std::vector<uint8_t> costs(16);
  for (int d = 0; d < 16; ++d) costs[d] = static_cast<uint8_t>(d % 5);
  for (int paths : {4, 8}) {
    std::vector<int16_t> sums;
    aggregateCosts(costs, s, {4, 40, paths}, &sums);
    for (int d = 0; d < 16; ++d) EXPECT_EQ(sums[d], paths * costs[d]) << "paths " << paths << " d " << d;
  }
}

TEST(AggregateCosts, TwoPixelsFollowTheRecurrenceAndTreatOutsideAsAbsent) {
  // One row of two pixels, 4 paths: the vertical paths and the right-to-left one start at
  // pixel 1 (L = C each), the left-to-right one comes from pixel 0, where L0 = C0:
  // L1(d) = C1(d) + min(L0(d), L0(d +- 1) + P1, min L0 + P2) - min L0, with L0 absent
  // outside pixel 0's interval 0..15.
  SearchIntervals s = SearchIntervals::full(1, 2, 32);
  std::vector<uint8_t> costs(32);
  for (int j = 0; j < 32; ++j) costs[j] = static_cast<uint8_t>(j % 7);
  const int p1 = 3, p2 = 20;
  auto l0 = [&](int d) { return d >= 0 && d < 16 ? int{costs[d]} : 1 << 14; };
  const int min0 = *std::min_element(costs.begin(), costs.begin() + 16);
  ASSERT_EQ(min0, 0);
  for (int lo1 : {16, 8}) {  // pixel 1 beside pixel 0's interval, or overlapping it
    s.width = {16, 16};
    s.lo = {0, static_cast<int16_t>(lo1)};
    s.index();
    std::vector<int16_t> sums;
    aggregateCosts(costs, s, {p1, p2, 4}, &sums);
    for (int j = 0; j < 16; ++j) {
      const int d = lo1 + j, c1 = costs[16 + j];
      const int best = std::min({l0(d), std::min(l0(d - 1), l0(d + 1)) + p1, min0 + p2});
      EXPECT_EQ(sums[16 + j], 3 * c1 + c1 + best - min0) << "pixel 1 from " << lo1 << ", d " << d;
    }
    // Beside the interval, past its first disparity, only the P2 term is there: had the
    // outside counted as zero cost, the sum would be 4 C instead.
    if (lo1 == 16) {
      EXPECT_EQ(sums[16 + 5], 4 * costs[16 + 5] + p2);
    }
  }
}

TEST(AggregateCosts, VectorKernelsMatchTheScalarReferenceBitForBit) {
  const SearchIntervals s = randomIntervals(23, 41, 64, 5);
  const std::vector<uint8_t> costs = randomCosts(s, 9);
  for (int paths : {4, 8}) {
    std::vector<int16_t> fast, reference;
    aggregateCosts(costs, s, {7, 90, paths}, &fast);
    aggregateCosts(costs, s, {7, 90, paths}, &reference, true);
    EXPECT_EQ(fast, reference) << "paths " << paths;
    const cv::Mat a = selectDisparities(fast, s, {10, 1});
    const cv::Mat b = selectDisparities(fast, s, {10, 1}, true);
    EXPECT_EQ(cv::countNonZero(a != b), 0);
  }
}

TEST(AggregateCosts, EqualSgmsDefinitionOnRandomAndDriftingIntervals) {
  // The kernels' shortcuts (compact cells read in place, the horizontal path's costs kept in
  // a register while its intervals drift by a pixel) against the recurrence written out.
  for (int kind = 0; kind < 2; ++kind) {
    const SearchIntervals s = kind == 0 ? randomIntervals(9, 37, 64, 3) : driftingIntervals(9, 61, 48, 4);
    const std::vector<uint8_t> costs = randomCosts(s, 11);
    for (int paths : {4, 8}) {
      const SgmPenalties pen{5, 60, paths};
      const std::vector<int> expected = definitionSums(costs, s, pen);
      for (bool scalar : {false, true}) {
        std::vector<int16_t> sums;
        aggregateCosts(costs, s, pen, &sums, scalar);
        ASSERT_EQ(sums.size(), expected.size());
        int wrong = 0;
        for (size_t i = 0; i < sums.size(); ++i) wrong += sums[i] != expected[i];
        EXPECT_EQ(wrong, 0) << (kind == 0 ? "random" : "drifting") << " intervals, paths " << paths
                            << (scalar ? ", scalar" : ", vector");
      }
    }
  }
}

TEST(AggregateCosts, WantedRowsGetTheWholeAggregationsSumsFromARowBuffer) {
  // The matcher aggregates rows it only needs for the vertical paths to settle, and takes
  // each wanted row's final sums from a row buffer: they must be the full aggregation's.
  const SearchIntervals s = driftingIntervals(14, 45, 64, 8);
  const std::vector<uint8_t> costs = randomCosts(s, 5);
  for (int paths : {4, 8}) {
    const SgmPenalties pen{4, 40, paths};
    std::vector<int16_t> full;
    aggregateCosts(costs, s, pen, &full);
    std::vector<int16_t> sums(costs.size(), 1234);  // stale values: none may be read
    std::vector<int> seen;
    int wrong = 0;
    satloc::stereo::detail::Aggregation().run(
        costs, s, pen, false, &sums,
        [&](int y, const int16_t* row_sums) {
          seen.push_back(y);
          const int64_t first = s.start[static_cast<size_t>(y) * s.cols];
          const int64_t n = s.start[static_cast<size_t>(y + 1) * s.cols] - first;
          for (int64_t i = 0; i < n; ++i) wrong += row_sums[i] != full[static_cast<size_t>(first + i)];
        },
        cv::Range(3, 9));
    EXPECT_EQ(seen, (std::vector<int>{8, 7, 6, 5, 4, 3})) << "paths " << paths;
    EXPECT_EQ(wrong, 0) << "paths " << paths;
  }
}

TEST(AggregateCosts, RefusesPenaltiesThatWouldOverflow) {
  const SearchIntervals s = SearchIntervals::full(1, 1, 16);
  std::vector<uint8_t> costs(16, 0);
  std::vector<int16_t> sums;
  EXPECT_THROW(aggregateCosts(costs, s, {10, 5000, 8}, &sums), StereoError);
  EXPECT_THROW(aggregateCosts(costs, s, {10, 10, 8}, &sums), StereoError);
  EXPECT_THROW(aggregateCosts(costs, s, {1, 10, 6}, &sums), StereoError);
}

TEST(SelectDisparities, RefinesUniqueWinnersAndRejectsTheRest) {
  SearchIntervals s = SearchIntervals::full(1, 40, 32);
  std::vector<int16_t> sums(static_cast<size_t>(s.total()), 100);
  auto at = [&](int x, int d) -> int16_t& { return sums[static_cast<size_t>(s.start[x] + d)]; };
  // x = 30: a symmetric valley at 10 (10.0 exactly); x = 31: lopsided, the vertex at 12.25.
  at(30, 9) = 60, at(30, 10) = 40, at(30, 11) = 60;
  at(31, 11) = 70, at(31, 12) = 40, at(31, 13) = 50;  // vertex 12 + (70-50)/(2*(70+50-80)) = 12.25
  // x = 32: two valleys (12 and 20) of nearly equal sums: not unique.
  at(32, 12) = 40, at(32, 20) = 42;
  const cv::Mat d = selectDisparities(sums, s, {10, -1});
  EXPECT_EQ(d.at<int16_t>(0, 30), 160);
  EXPECT_EQ(d.at<int16_t>(0, 31), 196);  // 12.25 x 16
  EXPECT_EQ(d.at<int16_t>(0, 32), -16);
  // A winner at an inner edge of its interval: the minimum may lie outside, rejected.
  SearchIntervals e = SearchIntervals::full(1, 40, 32);
  e.width.assign(40, 16);
  e.lo.assign(40, 8);
  e.index();
  std::vector<int16_t> edge(static_cast<size_t>(e.total()), 100);
  edge[static_cast<size_t>(e.start[30])] = 10;  // d = 8, the interval's first
  EXPECT_EQ(selectDisparities(edge, e, {10, -1}).at<int16_t>(0, 30), -16);
}

TEST(SelectDisparities, LeftRightCheckRejectsAPixelItsRightPixelDisowns) {
  SearchIntervals s = SearchIntervals::full(1, 40, 16);
  std::vector<int16_t> sums(static_cast<size_t>(s.total()), 200);
  auto at = [&](int x, int d) -> int16_t& { return sums[static_cast<size_t>(s.start[x] + d)]; };
  // x = 25 (d 5) and x = 30 (d 10) both land on the right pixel 20; x = 30 wins it (cheaper),
  // so x = 25 fails the check; x = 35 (d 4) lands on 31, which nobody else claims.
  at(25, 5) = 50;
  at(30, 10) = 20;
  at(35, 4) = 50;
  const cv::Mat d = selectDisparities(sums, s, {0, 1});
  EXPECT_EQ(d.at<int16_t>(0, 30), 160);
  EXPECT_EQ(d.at<int16_t>(0, 25), -16);
  EXPECT_EQ(d.at<int16_t>(0, 35), 64);
}

TEST(BoundedSgm, ConstantAndSlantedPlanesAreRecovered) {
  for (const auto& plane : {std::vector<double>{12.25, 0.0, 0.0}, std::vector<double>{6.0, 0.03, 0.02}}) {
    const Pair pair = renderPlane({320, 240}, plane[0], plane[1], plane[2], 7);
    for (int levels : {1, 4}) {
      MrSgbm matcher(tsgm(levels));
      const cv::Mat disp = matcher.compute(pair.left, pair.right);
      const PlaneErrors e = scorePlane(disp, plane[0], plane[1], plane[2], 8);
      EXPECT_GT(e.density, 0.97) << "levels " << levels << " a " << plane[0];
      EXPECT_GT(e.within_half, 0.97) << "levels " << levels << " a " << plane[0];
      EXPECT_LT(e.median_abs, 0.2) << "levels " << levels << " a " << plane[0];
    }
  }
}

TEST(BoundedSgm, SeparatesAnOccludingSquareFromItsBackground) {
  const cv::Rect square(120, 70, 80, 80);
  const Pair pair = renderOcclusion({320, 240}, 6.0, 22.0, square);
  MrSgbm matcher(tsgm(4));
  const cv::Mat disp = matcher.compute(pair.left, pair.right);
  int front = 0, back = 0, n_front = 0, n_back = 0;
  for (int y = 20; y < 220; ++y)
    for (int x = 40; x < 300; ++x) {
      const float d = disp.at<float>(y, x);
      if (cv::Rect(square.x + 4, square.y + 4, square.width - 8, square.height - 8).contains({x, y})) {
        ++n_front;
        front += std::abs(d - 22.0f) < 1.0f;
      } else if (!cv::Rect(square.x - 24, square.y - 4, square.width + 28, square.height + 8).contains({x, y})) {
        ++n_back;
        back += std::abs(d - 6.0f) < 1.0f;
      }
    }
  EXPECT_GT(front, 0.95 * n_front);
  EXPECT_GT(back, 0.95 * n_back);
}

TEST(BoundedSgm, ModeNameAndParametersAreChecked) {
  EXPECT_EQ(sgbmModeFromString("tsgm"), SgbmMode::kBounded);
  StereoParams p = tsgm(4);
  p.sgm_paths = 6;
  EXPECT_THROW(MrSgbm{p}, StereoError);
  p = tsgm(4);
  p.p1 = 10;
  p.p2 = 5000;
  EXPECT_THROW(MrSgbm{p}, StereoError);
  p = tsgm(4);
  p.search_width = 0;
  EXPECT_THROW(MrSgbm{p}, StereoError);
}

// Every copy of the kernels this CPU runs (the baseline one too, which the matcher does not
// pick on an AVX2 machine) gives the scalar reference's results on random inputs.
TEST(SgmKernels, EveryCopyMatchesTheScalarReference) {
  namespace d = satloc::stereo::detail;
  const std::vector<const d::SgmKernels*> copies = d::sgmKernelCopies();
  ASSERT_GE(copies.size(), 2u);
  ASSERT_STREQ(copies[0]->name, "scalar");
  const SearchIntervals s = randomIntervals(2, 57, 64, 11);
  cv::RNG rng(13);
  std::vector<uint8_t> costs(static_cast<size_t>(s.total()));
  for (auto& c : costs) c = static_cast<uint8_t>(rng.uniform(0, 25));
  std::vector<uint32_t> left(57), right(57);
  for (size_t i = 0; i < left.size(); ++i) {
    left[i] = static_cast<uint32_t>(rng.uniform(0, 1 << 24));
    right[i] = static_cast<uint32_t>(rng.uniform(0, 1 << 24));
  }
  cv::Mat image(7, 57 + 8, CV_8U);
  rng.fill(image, cv::RNG::UNIFORM, 0, 256);
  struct Out {
    std::vector<int16_t> sums, index, best, around;
    std::vector<uint8_t> costs;
    std::vector<uint32_t> census;
  };
  auto run = [&](const d::SgmKernels& k) {
    Out o;
    o.sums.assign(costs.size(), 0);
    std::vector<int16_t> scratch(8 * 66);
    const d::RowView a{costs.data(), o.sums.data(), s.lo.data(), s.width.data(), s.start.data(), s.cols,
                       o.sums.data()};
    const d::RowView b{costs.data(),      o.sums.data(),        s.lo.data() + 57, s.width.data() + 57,
                       s.start.data() + 57, s.cols, o.sums.data() + s.start[57]};
    k.horizontal_rows(a, b, true, 5, 70, scratch.data(), 64);
    // One vertical row from the virtual start and one from row a, 3 paths.
    std::vector<int16_t> cells(3 * (2 * (57 * 68 + 4) + 2 * 57 + 66), d::kAbsent), start(66, 0);
    start.front() = start.back() = d::kAbsent;
    d::VerticalState states[3];
    d::VerticalState* state[3];
    for (int p = 0; p < 3; ++p) {
      int16_t* base = cells.data() + p * (2 * (57 * 68 + 4) + 2 * 57 + 66);
      states[p] = {{base, base + 57 * 68 + 4}, {base + 2 * (57 * 68 + 4), base + 2 * (57 * 68 + 4) + 57},
                   base + 2 * (57 * 68 + 4) + 2 * 57};
      state[p] = &states[p];
    }
    k.vertical_row(a, nullptr, 3, 5, 70, state, start.data(), false);
    for (auto& st : states) {
      std::swap(st.cells[0], st.cells[1]);
      std::swap(st.least[0], st.least[1]);
    }
    k.vertical_row(b, &a, 3, 5, 70, state, start.data(), false);
    o.index.resize(57);
    o.best.resize(57);
    o.around.resize(2 * 57);
    k.winners_row(o.sums.data() + s.start[57], s.lo.data() + 57, s.width.data() + 57, s.start.data() + 57, 57, 64, 10,
                  o.index.data(), o.best.data(), o.around.data());
    o.costs.resize(static_cast<size_t>(s.start[57]));
    k.cost_row(left.data(), right.data(), 57, s.lo.data(), s.width.data(), 9, 4, o.costs.data());
    const uint8_t* rows[7];
    for (int i = 0; i < 7; ++i) rows[i] = image.ptr<uint8_t>(i) + 4;
    std::vector<uint8_t> planes(3 * 57);
    o.census.resize(57);
    k.census_row(rows, 57, planes.data(), o.census.data());
    return o;
  };
  const Out reference = run(*copies[0]);
  for (size_t c = 1; c < copies.size(); ++c) {
    const Out o = run(*copies[c]);
    EXPECT_EQ(o.sums, reference.sums) << copies[c]->name;
    EXPECT_EQ(o.index, reference.index) << copies[c]->name;
    EXPECT_EQ(o.best, reference.best) << copies[c]->name;
    EXPECT_EQ(o.around, reference.around) << copies[c]->name;
    EXPECT_EQ(o.costs, reference.costs) << copies[c]->name;
    EXPECT_EQ(o.census, reference.census) << copies[c]->name;
  }
}

TEST(MatchingCosts, AMatchBeforeTheFirstRealColumnCostsTheOutsideCost) {
  const Pair pair = renderPlane({64, 12}, 3.0, 0.0, 0.0, 4);
  const cv::Mat cl = censusTransform(pair.left), cr = censusTransform(pair.right);
  const SearchIntervals s = SearchIntervals::full(pair.left.rows, pair.left.cols, 16);
  std::vector<uint8_t> costs;
  matchingCosts(cl, cr, 0, s, &costs, false, 5, 7);
  for (int x = 0; x < 24; ++x)
    for (int d = 0; d < 16; ++d) {
      const uint8_t c = costs[static_cast<size_t>(s.start[static_cast<size_t>(6 * 64 + x)] + d)];
      if (x - d < 5) {
        EXPECT_EQ(c, 7) << "x " << x << " d " << d;
      }
    }
}

TEST(BoundedSgm, TheLeftBandIsMatchedOnlyWithItsBorderFilled) {
  // d = 12: the left image's first 12 columns have their match left of the right image.
  const Pair pair = renderPlane({320, 240}, 12.0, 0.0, 0.0, 7);
  for (bool fill : {true, false}) {
    StereoParams p = tsgm(4);
    p.fill_left_border = fill;
    MrSgbm matcher(p);
    const cv::Mat disp = matcher.compute(pair.left, pair.right);
    int valid = 0, right = 0, n = 0;
    for (int y = 8; y < 232; ++y)
      for (int x = 2; x < 12; ++x, ++n) {
        const float d = disp.at<float>(y, x);
        valid += d >= 0.0f;
        right += std::abs(d - 12.0f) < 1.0f;
      }
    if (fill) {
      EXPECT_GT(right, 0.9 * n);
    } else {
      EXPECT_EQ(valid, 0);
    }
  }
}
