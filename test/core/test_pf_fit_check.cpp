// Known-answer tests of FitCheck (fit_check.h): the fading sums of each offset's log likelihood
// ratio, the verdict, the doubt radius; ParticleFilter::injectAround; and the Localizer on the
// synthetic world with a tight start locked 8 m ahead of the truth: silent without the check,
// contradicted within a few seconds with it, and back on the truth with the recovery.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "satloc/pf/fit_check.h"
#include "satloc/pf/localizer.h"
#include "satloc/pf/pf_map.h"
#include "satloc/pf/synthetic.h"

using namespace satloc::pf;

namespace {

// A score peaked at `truth`: -k times the squared distance (nats).
FitCheck::Score peakedAt(const Pose2& truth, double k) {
  return [truth, k](const Pose2& p) { return -k * (std::pow(p.x - truth.x, 2) + std::pow(p.y - truth.y, 2)); };
}

FitCheckParams onParams() {
  FitCheckParams p;
  p.enabled = true;
  p.radius_m = 10.0;
  p.step_m = 1.0;
  p.memory_frames = 10.0;
  p.contradiction_nats = 100.0;
  p.min_offset_m = 3.0;
  return p;
}

}  // namespace

TEST(PfFitCheck, TheSumsFadeAndContradictOnceTheBetterOffsetHasGatheredEnough) {
  FitCheck fit(onParams());
  const Pose2 estimate{0.0, 0.0, M_PI / 2.0};
  // The truth 8 m north of the estimate: each frame the offset (0, 8) scores 64 k better than
  // the estimate; with k = 0.5, 32 nats a frame, summed with a fade of 0.9.
  const FitCheck::Score score = peakedAt({0.0, 8.0, M_PI / 2.0}, 0.5);
  double expected = 0.0;
  int first = -1;
  for (int frame = 1; frame <= 20; ++frame) {
    fit.update(estimate, score);
    expected = 0.9 * expected + 32.0;
    EXPECT_NEAR(fit.advantage(), expected, 1e-9) << frame;
    EXPECT_NEAR(fit.bestOffset().x(), 0.0, 1e-12);
    EXPECT_NEAR(fit.bestOffset().y(), 8.0, 1e-12);
    if (fit.contradicted() && first < 0) first = frame;
  }
  // 32 (1 - 0.9^n) / 0.1 >= 100 first at n = 4 (32, 60.8, 86.7, 110.1).
  EXPECT_EQ(first, 4);
  EXPECT_EQ(fit.frames(), 20);
  // The margin: the best place more than 3 m from (0, 8) is sqrt(10) m from it, (1, 5) or
  // (3, 7): 0.5 (64 - 10) = 27 a frame, so the margin is 5 a frame, summed as the advantage.
  EXPECT_NEAR(fit.margin(), expected * 5.0 / 32.0, 1e-9);
  EXPECT_NEAR(fit.doubtRadius(), 8.0, 1e-12);  // sure: the whole offset
  fit.reset();
  EXPECT_EQ(fit.frames(), 0);
  EXPECT_FALSE(fit.contradicted());
  fit.update(estimate, score);  // 32 of 100 nats: the radius reaches 32 % of the way
  EXPECT_NEAR(fit.doubtRadius(), 8.0 * 0.32, 1e-9);
}

TEST(PfFitCheck, AnEstimateOnTheTruthIsNeverContradictedAndOffsetsNearItNeverCount) {
  FitCheck fit(onParams());
  const Pose2 estimate{5.0, 5.0, 0.3};
  for (int frame = 0; frame < 50; ++frame) fit.update(estimate, peakedAt(estimate, 1.0));
  EXPECT_LT(fit.advantage(), 0.0);
  EXPECT_FALSE(fit.contradicted());
  EXPECT_DOUBLE_EQ(fit.doubtRadius(), 0.0);
  // The truth 2 m east: inside min_offset_m, so its own offset is no probe; the nearest probe
  // beyond, 3 m east, is 1 m from it (ratio 4 - 1 = 3 a frame).
  FitCheck near(onParams());
  for (int frame = 0; frame < 50; ++frame) near.update(estimate, peakedAt(shifted(estimate, {2.0, 0.0}), 1.0));
  EXPECT_NEAR(near.bestOffset().x(), 3.0, 1e-12);
  EXPECT_NEAR(near.advantage(), 3.0 * (1.0 - std::pow(0.9, 50)) / 0.1, 1e-9);
  EXPECT_FALSE(near.contradicted());
}

TEST(PfFitCheck, TheRegionHoldsTheProbesTheObservationsCannotTellFromTheBest) {
  FitCheck fit(onParams());
  const Pose2 estimate{3.0, -2.0, 0.0};
  // On the truth: a probe d away sums -0.5 |d|^2 S, S = (1 - 0.9^20) / 0.1 after 20 frames.
  for (int frame = 0; frame < 20; ++frame) fit.update(estimate, peakedAt(estimate, 0.5));
  const double s = (1.0 - std::pow(0.9, 20)) / 0.1;
  // Within 100 nats: |d| <= sqrt(100 / (0.5 S)) = 4.77 m; the farthest probe inside is (4, 2).
  EXPECT_NEAR(fit.regionRadius(100.0), std::hypot(4.0, 2.0), 1e-12);
  EXPECT_NEAR(std::sqrt(100.0 / (0.5 * s)), 4.77, 0.01);
  EXPECT_DOUBLE_EQ(fit.regionRadius(0.1), 0.0);  // every probe is worse by more: the estimate alone
  // A flat score (a road the map cannot place the car on): every probe is in the region.
  FitCheck flat(onParams());
  for (int frame = 0; frame < 20; ++frame) flat.update(estimate, [](const Pose2&) { return -1.0; });
  EXPECT_NEAR(flat.regionRadius(3.0), 10.0, 1e-12);
}

TEST(PfFitCheck, TwoEquallyGoodPlacesContradictButHaveNoMargin) {
  FitCheck fit(onParams());
  const Pose2 estimate{0.0, 0.0, 0.0};
  const FitCheck::Score north = peakedAt({0.0, 8.0, 0.0}, 0.5), south = peakedAt({0.0, -8.0, 0.0}, 0.5);
  for (int frame = 0; frame < 20; ++frame) {
    fit.update(estimate, [&](const Pose2& p) { return std::max(north(p), south(p)); });
  }
  EXPECT_TRUE(fit.contradicted());  // the estimate is wrong either way ...
  EXPECT_NEAR(fit.margin(), 0.0, 1e-9);  // ... but which place is right is a guess
}

TEST(PfFitCheck, OffIsSilentAndANonFiniteEstimateScoreSkipsTheFrame) {
  FitCheckParams off = onParams();
  off.enabled = false;
  FitCheck fit(off);
  fit.update({0.0, 0.0, 0.0}, peakedAt({8.0, 0.0, 0.0}, 10.0));
  EXPECT_EQ(fit.frames(), 0);
  EXPECT_FALSE(fit.contradicted());
  FitCheck nan(onParams());
  nan.update({0.0, 0.0, 0.0}, [](const Pose2&) { return std::nan(""); });
  EXPECT_EQ(nan.frames(), 0);
  // A probe whose score is not finite counts as the floor (-50 a frame), never as better.
  FitCheck holes(onParams());
  holes.update({0.0, 0.0, 0.0}, [](const Pose2& p) { return p.x > 4.0 ? std::nan("") : -std::abs(p.x); });
  EXPECT_LE(holes.bestOffset().x(), 4.0);
}

TEST(PfFitCheck, ParametersOutOfRangeAreRefusedByName) {
  FitCheckParams p = onParams();
  p.step_m = 0.0;
  EXPECT_THROW({ FitCheck f(p); }, std::invalid_argument);
  p = onParams();
  p.memory_frames = 0.5;
  try {
    FitCheck f(p);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("memory_frames"), std::string::npos);
  }
}

TEST(PfFitCheck, EvenSubsampleSpreadsOverTheOrder) {
  std::vector<Eigen::Vector2f> points;
  for (int i = 0; i < 10; ++i) points.emplace_back(static_cast<float>(i), 0.0f);
  const std::vector<Eigen::Vector2f> four = ParticleFilter::evenSubsample(points, 4);
  ASSERT_EQ(four.size(), 4u);
  const float expected[4] = {0.0f, 2.0f, 5.0f, 7.0f};  // k * 10 / 4
  for (int k = 0; k < 4; ++k) EXPECT_EQ(four[k].x(), expected[k]);
  EXPECT_EQ(ParticleFilter::evenSubsample(points, 50).size(), 10u);
  EXPECT_TRUE(ParticleFilter::evenSubsample({}, 3).empty());
}

TEST(PfFitCheck, InjectMovesTheShareWithEqualWeightsAndKeepsTheSpeeds) {
  PfParams params;
  params.seed = 3;
  ParticleFilter f(params);
  f.initKnown(0.0, {0.0, 0.0, 0.0}, Eigen::Vector3d(0.01, 0.01, 0.0001).asDiagonal(), 7.0, 4000);
  const std::size_t moved = f.inject(0.5, [](std::mt19937_64&) { return Pose2{50.0, -20.0, 1.0}; });
  EXPECT_NEAR(static_cast<double>(moved), 2000.0, 150.0);  // binomial(4000, 0.5): sd 32
  std::size_t there = 0;
  const Particles& P = f.particles();
  for (std::size_t i = 0; i < P.size(); ++i) {
    if (P.x[i] == 50.0 && P.y[i] == -20.0 && P.theta[i] == 1.0) ++there;
    EXPECT_DOUBLE_EQ(P.v[i], 7.0);  // the speed stays
    EXPECT_DOUBLE_EQ(P.log_weight[i], P.log_weight[0]);
  }
  EXPECT_EQ(there, moved);
  EXPECT_THROW(f.inject(1.5, [](std::mt19937_64&) { return Pose2{}; }), std::invalid_argument);
}

namespace {

// The L drive of the synthetic world with a tight known start `ahead_m` ahead of the truth
// along the road: the online errors per frame, and the localizer's last state.
struct LockedRun {
  std::vector<double> err_m;
  std::vector<bool> lost;
  std::vector<double> radius95_m;
  int recoveries = 0;
};

LockedRun lockedStart(const LocalizerParams& params, double ahead_m) {
  SyntheticWorldParams wp;
  wp.seed = 5;
  const SyntheticWorld world = makeSyntheticWorld(wp);
  const std::vector<Pose2> truth = syntheticPoses(lDrive(world));
  Localizer loc(params);
  loc.setMap(std::make_shared<const PfMap>(
      buildPfMap(world.grid, world.road, world.features, satloc::maps::LayerParams{})));
  const Pose2 start = shifted(truth[0], ahead_m * Eigen::Vector2d(std::cos(truth[0].theta), std::sin(truth[0].theta)));
  loc.initKnown(0.0, start, Eigen::Vector3d(0.09, 0.09, 1e-4).asDiagonal(), 10.0, 1000);
  std::mt19937_64 rng(5);
  LockedRun r;
  for (std::size_t k = 1; k < truth.size(); ++k) {
    FrameInput in;
    in.stamp = 0.1 * static_cast<double>(k);
    in.step = syntheticStep(truth[k - 1], truth[k], 0.1, 0.0, 0.0, 0.0, rng);  // exact VO: the lock is the map's
    in.top_view = syntheticTopView(world, truth[k], TopViewParams{}, rng);
    loc.update(in);
    loc.setFit(false, 0.0);
    const Pose2 est = loc.online();
    r.err_m.push_back(std::hypot(est.x - truth[k].x, est.y - truth[k].y));
    r.lost.push_back(loc.integrityPath().back().lost);
    r.radius95_m.push_back(loc.integrityPath().back().radius95_m);
  }
  r.recoveries = loc.fitRecoveries();
  return r;
}

LocalizerParams lockedParams() {
  LocalizerParams p;
  p.pf.seed = 5;
  p.pf.motion.sigma_v_mps = 0.02;  // a tight cloud that its motion noise cannot spread 8 m
  p.pf.motion.sigma_theta_rad = 1e-4;
  return p;
}

}  // namespace

TEST(PfFitCheck, ATightLockAheadOfTheTruthIsSilentWithoutTheCheckAndFoundWithIt) {
  LocalizerParams params = lockedParams();
  const LockedRun silent = lockedStart(params, 8.0);
  // The premise: the filter alone stays off (its cloud never reaches the truth) and says nothing.
  EXPECT_GT(silent.err_m[20], 5.0);
  EXPECT_FALSE(silent.lost[20]);

  params.fit.enabled = true;
  const LockedRun flagged = lockedStart(params, 8.0);
  EXPECT_EQ(flagged.err_m, silent.err_m);  // only flagged: the estimate is the same
  int first = -1;
  for (std::size_t k = 0; k < flagged.lost.size() && first < 0; ++k) first = flagged.lost[k] ? static_cast<int>(k) : -1;
  ASSERT_GE(first, 0);
  EXPECT_LE(first, 50);  // within 5 s
  EXPECT_LT(flagged.radius95_m[10], 3.0);  // tight before: the cloud's own radius ...
  EXPECT_GE(flagged.radius95_m[first], params.fit.radius_m);  // ... the probes' disc once contradicted

  params.fit_recover_share = 0.5;
  const LockedRun recovered = lockedStart(params, 8.0);
  EXPECT_GE(recovered.recoveries, 1);
  double worst_late = 0.0;
  for (std::size_t k = recovered.err_m.size() - 30; k < recovered.err_m.size(); ++k) {
    worst_late = std::max(worst_late, recovered.err_m[k]);
  }
  EXPECT_LT(worst_late, 2.0);
}

TEST(PfFitCheck, AnEstimateOnTheTruthIsNeverFlaggedOnTheSyntheticDrive) {
  LocalizerParams params = lockedParams();
  params.fit.enabled = true;
  params.fit_recover_share = 0.5;
  const LockedRun r = lockedStart(params, 0.0);
  EXPECT_EQ(r.recoveries, 0);
  for (std::size_t k = 0; k < r.lost.size(); ++k) EXPECT_FALSE(r.lost[k]) << k;
}
