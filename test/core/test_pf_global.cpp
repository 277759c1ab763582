// Global localization aids, each with a known answer. Hypothesis-keeping resampling: the labels
// of separated blobs, the weights and particle floors it keeps, that children stay in their
// own hypothesis in proportion to the weights there, and what it drops. The road's direction:
// along the synthetic roads, and the share of global-init headings that take it.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <algorithm>
#include <memory>
#include <optional>
#include <set>

#include "satloc/pf/hypotheses.h"
#include "satloc/pf/localizer.h"
#include "satloc/pf/particle_filter.h"
#include "satloc/pf/synthetic.h"

using namespace satloc::pf;

namespace {

constexpr double kPi = 3.14159265358979323846;

// `n` particles spread uniformly over a square of side `side_m` at (x, y), heading theta +- 0.1 rad.
void addBlob(Particles* P, std::size_t n, double x, double y, double theta, double side_m, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (std::size_t i = 0; i < n; ++i) {
    P->x.push_back(x + side_m * u(*rng));
    P->y.push_back(y + side_m * u(*rng));
    P->theta.push_back(std::remainder(theta + 0.2 * u(*rng), 2.0 * kPi));
    P->v.push_back(0.0);
    P->log_weight.push_back(0.0);
  }
}

}  // namespace

TEST(PfHypotheses, SeparatedBlobsAndOppositeHeadingsAreHypothesesAndTheHeadingWraps) {
  std::mt19937_64 rng(1);
  Particles P;
  addBlob(&P, 300, 0.0, 0.0, 0.0, 20.0, &rng);        // east
  addBlob(&P, 300, 0.0, 0.0, kPi, 20.0, &rng);        // the same street, westwards
  addBlob(&P, 300, 200.0, 50.0, kPi / 2, 20.0, &rng);  // 200 m away
  addBlob(&P, 300, -300.0, 0.0, kPi - 0.05, 4.0, &rng);  // across the +-pi seam: one hypothesis
  int count = 0;
  const std::vector<int32_t> label = labelHypotheses(P, 5.0, kPi / 4, &count);
  EXPECT_EQ(count, 4);
  for (int b = 0; b < 4; ++b) {
    std::set<int32_t> in_blob(label.begin() + 300 * b, label.begin() + 300 * (b + 1));
    EXPECT_EQ(in_blob.size(), 1u) << "blob " << b;
  }
  EXPECT_NE(label[0], label[300]);
  EXPECT_NE(label[0], label[600]);
  EXPECT_NE(label[300], label[900]);
}

TEST(PfHypotheses, EachKeepsItsWeightAndAFloorOfParticles) {
  std::mt19937_64 rng(2);
  Particles P;
  addBlob(&P, 500, 0.0, 0.0, 0.0, 10.0, &rng);
  addBlob(&P, 500, 300.0, 0.0, 0.0, 10.0, &rng);
  addBlob(&P, 500, 600.0, 0.0, 0.0, 10.0, &rng);
  // Shares 0.9885, 0.0105 and 1e-3; inside each blob the weights grow linearly with the index.
  const double shares[3] = {0.9885, 0.0105, 0.001};
  std::vector<double> w(1500);
  for (int b = 0; b < 3; ++b) {
    for (int i = 0; i < 500; ++i) w[500 * b + i] = shares[b] * (i + 1) / (500.0 * 501.0 / 2.0);
  }
  HypothesisParams hp;
  hp.min_particles = 100;
  hp.min_share = 1e-4;
  const HypothesisResample r = resampleHypotheses(P, w, 1500, hp, rng);
  ASSERT_EQ(r.parents.size(), 1500u);
  EXPECT_EQ(r.hypotheses, 3);
  double kept[3] = {0, 0, 0};
  int children[3] = {0, 0, 0};
  double total = 0.0;
  for (std::size_t k = 0; k < 1500; ++k) {
    const int b = r.parents[k] / 500;
    kept[b] += std::exp(r.log_weight[k]);
    ++children[b];
    total += std::exp(r.log_weight[k]);
  }
  EXPECT_NEAR(total, 1.0, 1e-9);
  for (int b = 0; b < 3; ++b) EXPECT_NEAR(kept[b], shares[b], 1e-9) << "blob " << b;
  // Floors first (100 each), the remaining 1200 by share: 1186.2, 12.6, 1.2 -> 1186, 13, 1.
  EXPECT_EQ(children[0], 1286);
  EXPECT_EQ(children[1], 113);
  EXPECT_EQ(children[2], 101);
}

TEST(PfHypotheses, ChildrenWithinAHypothesisFollowItsWeights) {
  // Two blobs of 4 particles with weights 1:3 inside; over many trials each particle's mean
  // child count is (children of its blob) * (its weight within the blob).
  Particles P;
  std::mt19937_64 rng(3);
  addBlob(&P, 4, 0.0, 0.0, 0.0, 1.0, &rng);
  addBlob(&P, 4, 100.0, 0.0, 0.0, 1.0, &rng);
  const std::vector<double> w = {0.05, 0.15, 0.05, 0.15, 0.15, 0.05, 0.35, 0.05};
  HypothesisParams hp;
  hp.min_particles = 3;
  std::vector<double> mean(8, 0.0);
  const int trials = 20000;
  for (int t = 0; t < trials; ++t) {
    for (int32_t j : resampleHypotheses(P, w, 10, hp, rng).parents) mean[j] += 1.0 / trials;
  }
  // Shares 0.4 and 0.6: floors 3 + 3, the other 4 split 1.6 / 2.4 -> 2 and 2, so 5 and 5 children.
  const double expected[8] = {0.625, 1.875, 0.625, 1.875, 5 * 0.25, 5 * 0.0833333, 5 * 0.5833333, 5 * 0.0833333};
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(mean[i], expected[i], 0.02) << "particle " << i;
}

TEST(PfHypotheses, LightOnesAreDroppedAndTheRestRenormalized) {
  std::mt19937_64 rng(4);
  Particles P;
  addBlob(&P, 100, 0.0, 0.0, 0.0, 10.0, &rng);
  addBlob(&P, 100, 300.0, 0.0, 0.0, 10.0, &rng);
  addBlob(&P, 100, 600.0, 0.0, 0.0, 10.0, &rng);
  std::vector<double> w(300);
  for (int i = 0; i < 300; ++i) w[i] = (i < 100 ? 0.6 : i < 200 ? 0.4 - 1e-7 : 1e-7) / 100.0;
  HypothesisParams hp;
  hp.min_particles = 50;
  hp.min_share = 1e-4;  // the third blob's 1e-7 is under 1e-4 of the heaviest
  HypothesisResample r = resampleHypotheses(P, w, 300, hp, rng);
  EXPECT_EQ(r.hypotheses, 2);
  double first = 0.0;
  for (std::size_t k = 0; k < r.parents.size(); ++k) {
    EXPECT_LT(r.parents[k], 200);
    if (r.parents[k] < 100) first += std::exp(r.log_weight[k]);
  }
  EXPECT_NEAR(first, 0.6 / (1.0 - 1e-7), 1e-9);
  // max_hypotheses 1 keeps only the heaviest, with every child.
  hp.max_hypotheses = 1;
  r = resampleHypotheses(P, w, 300, hp, rng);
  EXPECT_EQ(r.hypotheses, 1);
  for (int32_t j : r.parents) EXPECT_LT(j, 100);
}

TEST(PfHypotheses, TheFilterKeepsTheExactShareOfALightHypothesisThatPlainResamplingLoses) {
  // 199 particles near the origin and one 300 m east, equal weights; three GPS fixes at the
  // origin with sigma 150 m each multiply the far one by exp(-2) relative to the near ones.
  // The far hypothesis' posterior share is then (1/200) e^-6 / Z, about 1.2e-5: plain
  // resampling of 200 particles loses it (it has 0.14 expected children after the first fix),
  // the hypothesis-keeping resampling keeps that share and 50 particles.
  std::mt19937_64 rng(5);
  Particles P;
  addBlob(&P, 199, 0.0, 0.0, 0.0, 10.0, &rng);
  addBlob(&P, 1, 300.0, 0.0, 0.0, 0.0, &rng);
  const double sigma = 150.0;
  const auto fix = [&](double x, double y) { return std::exp(-(x * x + y * y) / (2.0 * sigma * sigma)); };
  double near = 0.0;
  for (std::size_t i = 0; i < 199; ++i) near += std::pow(fix(P.x[i], P.y[i]), 3);
  const double far = std::pow(fix(P.x[199], P.y[199]), 3);
  const double expected_share = far / (far + near);
  int plain_survived = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    for (bool keep : {false, true}) {
      PfParams p;
      p.seed = seed;
      p.motion.sigma_theta_rad = p.motion.sigma_v_mps = 0.0;
      p.resample.ess_fraction = 1.0;  // resample every frame
      p.resample.hypotheses.enabled = keep;
      p.resample.hypotheses.min_particles = 50;
      ParticleFilter pf(p);
      pf.initParticles(0.0, P);
      for (int k = 1; k <= 3; ++k) {
        pf.predict(0.1 * k, OdometryStep{0.1, 0.0, 0.0});
        pf.weightGps(Eigen::Vector2d(0.0, 0.0), sigma);
        pf.finishFrame();
      }
      const std::vector<double> w = pf.weights();
      double far_share = 0.0;
      std::size_t far_count = 0;
      for (std::size_t i = 0; i < w.size(); ++i) {
        if (pf.particles().x[i] > 150.0) far_share += w[i], ++far_count;
      }
      if (keep) {
        EXPECT_NEAR(far_share, expected_share, 0.01 * expected_share) << "seed " << seed;
        EXPECT_EQ(far_count, 50u) << "seed " << seed;
        EXPECT_EQ(pf.stats().hypotheses, 2);
      } else {
        plain_survived += far_count > 0;
      }
    }
  }
  EXPECT_LE(plain_survived, 8);  // expected about 3 of 20
}

namespace {

// The distance between two axes (angles modulo pi), in [0, pi/2].
double axisDistance(double a, double b) {
  const double d = std::fmod(std::fabs(a - b), kPi);
  return std::min(d, kPi - d);
}

}  // namespace

TEST(PfRoadDirection, TheMapKnowsEachRoadsDirectionAwayFromIntersections) {
  const SyntheticWorld world = makeSyntheticWorld(SyntheticWorldParams{});
  const PfMap map = buildPfMap(world.grid, world.road, world.features, satloc::maps::LayerParams{});
  const auto at = [&](double x, double y) {
    const Eigen::Vector2d uv = map.grid.mapToPixel(Eigen::Vector2d(x, y));
    return map.roadDirection(uv.x(), uv.y());
  };
  // Half way between two crossings, on the centre line and 2 m to the side.
  const double mid_x = 0.5 * (world.road_x[0] + world.road_x[1]), mid_y = 0.5 * (world.road_y[0] + world.road_y[1]);
  for (double side : {0.0, 2.0}) {
    const float east_west = at(mid_x, world.road_y[1] + side), north_south = at(world.road_x[2] + side, mid_y);
    ASSERT_TRUE(std::isfinite(east_west) && std::isfinite(north_south));
    EXPECT_LT(axisDistance(east_west, 0.0), 0.05);
    EXPECT_LT(axisDistance(north_south, 0.5 * kPi), 0.05);
  }
  // A crossing has no single direction.
  EXPECT_FALSE(std::isfinite(at(world.road_x[1], world.road_y[1])));
}

TEST(PfRoadDirection, GlobalInitTakesTheRoadsDirectionForItsShare) {
  const SyntheticWorld world = makeSyntheticWorld(SyntheticWorldParams{});
  auto map = std::make_shared<const PfMap>(buildPfMap(world.grid, world.road, world.features, satloc::maps::LayerParams{}));
  for (double share : {0.0, 0.8}) {
    PfParams p;
    p.road_heading_share = share;
    p.road_heading_sigma_rad = 0.02;
    ParticleFilter pf(p);
    pf.setMap(map);
    pf.initGlobal(0.0, 10.0, 20000);
    // Away from the crossings (15 m), a particle is "along" when its heading is within 0.1 rad
    // of its road's axis; uniform headings are along with probability 4 * 0.1 / (2 pi) = 0.064.
    const Particles& P = pf.particles();
    int considered = 0, along = 0, eastwards = 0;
    for (std::size_t i = 0; i < P.size(); ++i) {
      double dx = 1e9, dy = 1e9;
      for (double x : world.road_x) dx = std::min(dx, std::fabs(P.x[i] - x));
      for (double y : world.road_y) dy = std::min(dy, std::fabs(P.y[i] - y));
      if (std::min(dx, dy) < 5.0 && std::max(dx, dy) > 15.0) {
        ++considered;
        const double axis = dy < dx ? 0.0 : 0.5 * kPi;
        const bool a = axisDistance(P.theta[i], axis) < 0.1;
        along += a;
        eastwards += a && axis == 0.0 && std::cos(P.theta[i]) > 0.0;
      }
    }
    ASSERT_GT(considered, 10000);
    const double expected = share + (1.0 - share) * 4.0 * 0.1 / (2.0 * kPi);
    EXPECT_NEAR(static_cast<double>(along) / considered, expected, 0.02) << "share " << share;
    if (share > 0.0) {
      EXPECT_NEAR(static_cast<double>(eastwards) / along, 0.25, 0.03);  // either way round
    }
  }
}

TEST(PfGlobalPhase, TheChamferBackgroundOfTheGlobalPhaseGivesWayToTrackingsOwn) {
  const SyntheticWorld world = makeSyntheticWorld(SyntheticWorldParams{});
  auto map = std::make_shared<const PfMap>(buildPfMap(world.grid, world.road, world.features, satloc::maps::LayerParams{}));
  LocalizerParams lp;
  lp.pf.weight.chamfer_background = 0.25;
  lp.global_chamfer_background = 1.0;
  lp.global_until_sigma_m = 1e6;  // any cloud has converged: the global phase ends after global_until_frames
  lp.global_until_frames = 3;
  Localizer loc(lp);
  loc.setMap(map);
  loc.initGlobal(0.0, 10.0, 2000);
  EXPECT_DOUBLE_EQ(loc.filter().params().weight.chamfer_background, 1.0);
  OdometryStep step;
  step.dt = 0.1, step.dd_obs = 1.0;
  for (int k = 1; k <= 3; ++k) {
    EXPECT_TRUE(loc.globalPhase()) << "frame " << k;
    loc.update(FrameInput{0.1 * k, step, {}, std::nullopt});
  }
  EXPECT_FALSE(loc.globalPhase());
  EXPECT_DOUBLE_EQ(loc.filter().params().weight.chamfer_background, 0.25);
  loc.initKnown(1.0, Pose2{world.road_x[1], world.road_y[0], 0.0}, Eigen::Matrix3d::Identity(), 10.0, 500);
  EXPECT_DOUBLE_EQ(loc.filter().params().weight.chamfer_background, 0.25);
  lp.global_chamfer_background = 2.0;
  Localizer bad(lp);
  bad.setMap(map);
  EXPECT_THROW(bad.initGlobal(0.0, 10.0, 100), std::invalid_argument);
}
