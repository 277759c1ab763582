// Known-answer test of LostMonitor: lost on the frame where the fast average of the log
// likelihood first falls lost_drop below the slow one; re-converged only after
// converged_frames tight frames of tracking in a row; armed only once the cloud has first
// converged. Localizer::relocalizeGlobal keeps the paths.
#include <gtest/gtest.h>

#include <cmath>

#include "satloc/pf/localizer.h"
#include "satloc/pf/lost_monitor.h"
#include "satloc/pf/synthetic.h"

using namespace satloc::pf;

namespace {

// A start at `t0` and converged_frames (3) tight frames at -4: the monitor is armed.
void armed(LostMonitor* m, double t0) {
  for (int k = 0; k < 4; ++k) EXPECT_EQ(m->update(t0 + 0.1 * k, -4.0, 0.5, true), LostMonitor::Event::kNone);
  EXPECT_TRUE(m->armed());
}

}  // namespace

TEST(PfLostMonitor, LostOnAFallOfTheLikelihoodAndReconvergedAfterTightFrames) {
  LostParams p;
  p.slow_rate = 0.0;  // the slow average stays at the first frame's -4
  p.fast_rate = 0.5;
  p.lost_drop = 5.0;
  p.converged_sigma_m = 2.0;
  p.converged_frames = 3;
  LostMonitor m(p);
  armed(&m, 0.6);
  EXPECT_EQ(m.update(1.0, -4.0, 0.5, true), LostMonitor::Event::kNone);
  // Ordinary ups and downs of 2-3 nats are no loss.
  EXPECT_EQ(m.update(1.1, -7.0, 0.5, true), LostMonitor::Event::kNone);  // fast -5.5
  EXPECT_EQ(m.update(1.2, -3.0, 0.5, true), LostMonitor::Event::kNone);  // fast -4.25
  EXPECT_FALSE(m.lost());
  // The jump: -20 gives fast -12.125, 8.1 below the slow -4.
  EXPECT_EQ(m.update(1.3, -20.0, 0.5, true), LostMonitor::Event::kLost);
  EXPECT_TRUE(m.lost());
  EXPECT_DOUBLE_EQ(m.lostSince(), 1.3);
  EXPECT_NEAR(m.drop(), 8.125, 1e-12);
  // A global re-localization: its frames do not count, however tight.
  EXPECT_EQ(m.update(1.4, -9.0, 0.5, false), LostMonitor::Event::kNone);
  EXPECT_EQ(m.update(1.5, -9.0, 300.0, true), LostMonitor::Event::kNone);
  EXPECT_EQ(m.update(1.6, -9.0, 1.0, true), LostMonitor::Event::kNone);
  EXPECT_EQ(m.update(1.7, -9.0, 5.0, true), LostMonitor::Event::kNone);  // a wide cloud restarts the count
  EXPECT_EQ(m.update(1.8, -9.0, 1.0, true), LostMonitor::Event::kNone);
  EXPECT_EQ(m.update(1.9, -9.0, 1.0, true), LostMonitor::Event::kNone);
  EXPECT_TRUE(m.lost());
  EXPECT_EQ(m.update(2.0, -9.0, 1.0, true), LostMonitor::Event::kReconverged);
  EXPECT_FALSE(m.lost());
  EXPECT_DOUBLE_EQ(m.lostSince(), 1.3);
  // The new place's likelihood (-9) is the new baseline: -9 is no loss there.
  EXPECT_EQ(m.update(2.1, -9.0, 1.0, true), LostMonitor::Event::kNone);
  EXPECT_NEAR(m.drop(), 0.0, 1e-9);
  // Lost again, with no global phase after it: a tight cloud, whatever its likelihood, stays
  // lost; recovery particles spread it, and then tight frames re-converge it.
  LostMonitor stay(p);
  armed(&stay, 0.6);
  stay.update(1.0, -4.0, 0.5, true);
  EXPECT_EQ(stay.update(1.1, -20.0, 0.5, true), LostMonitor::Event::kLost);
  for (int k = 0; k < 20; ++k) EXPECT_EQ(stay.update(1.2 + 0.1 * k, -4.0, 0.5, true), LostMonitor::Event::kNone);
  EXPECT_TRUE(stay.lost());
  EXPECT_EQ(stay.update(3.2, -4.0, 50.0, true, 300), LostMonitor::Event::kNone);
  EXPECT_EQ(stay.update(3.3, -4.0, 0.5, true), LostMonitor::Event::kNone);
  EXPECT_EQ(stay.update(3.4, -4.0, 0.5, true), LostMonitor::Event::kNone);
  EXPECT_EQ(stay.update(3.5, -4.0, 0.5, true), LostMonitor::Event::kReconverged);
  // Off (lost_drop 0): never lost.
  p.lost_drop = 0.0;
  LostMonitor off(p);
  armed(&off, 0.6);
  off.update(1.0, -4.0, 0.5, true);
  EXPECT_EQ(off.update(1.1, -1000.0, 0.5, true), LostMonitor::Event::kNone);
}

// A start whose cloud is still wide: its likelihood falls by tens of nats while the cloud finds
// its place (demo's known start: 56 nats in the second frame), which is no loss. The monitor
// arms once the cloud has been tight for converged_frames frames, and a fall counts from then;
// a global phase disarms it again.
TEST(PfLostMonitor, NoLossWhileTheCloudFirstConverges) {
  LostParams p;
  p.converged_frames = 3;
  LostMonitor m(p);
  EXPECT_EQ(m.update(0.0, -4.0, 5.0, true), LostMonitor::Event::kNone);
  EXPECT_EQ(m.update(0.1, -60.0, 5.0, true), LostMonitor::Event::kNone);
  EXPECT_EQ(m.update(0.2, -30.0, 1.5, true), LostMonitor::Event::kNone);
  EXPECT_EQ(m.update(0.3, -30.0, 3.0, true), LostMonitor::Event::kNone);  // wide again: the count restarts
  EXPECT_FALSE(m.armed());
  for (int k = 4; k < 7; ++k) EXPECT_EQ(m.update(0.1 * k, -8.0, 1.0, true), LostMonitor::Event::kNone);
  EXPECT_TRUE(m.armed());
  EXPECT_FALSE(m.lost());
  EXPECT_EQ(m.update(0.7, -40.0, 1.0, true), LostMonitor::Event::kLost);  // from -8: fast -17.6
  m.reset();
  EXPECT_FALSE(m.armed());
  EXPECT_EQ(m.update(1.0, -4.0, 0.5, true), LostMonitor::Event::kNone);
  EXPECT_EQ(m.update(1.1, -4.0, 0.5, false), LostMonitor::Event::kNone);  // global phase
  EXPECT_FALSE(m.armed());
}

TEST(PfRelocalize, GlobalLocalizationMidDriveKeepsThePathsSoFar) {
  const SyntheticWorld world = makeSyntheticWorld(SyntheticWorldParams{});
  auto map = std::make_shared<const PfMap>(buildPfMap(world.grid, world.road, world.features, satloc::maps::LayerParams{}));
  Localizer loc(LocalizerParams{});
  loc.setMap(map);
  loc.initKnown(0.0, Pose2{world.road_x[1], world.road_y[0], 0.0}, Eigen::Matrix3d::Identity() * 0.01, 10.0, 500);
  OdometryStep step;
  step.dt = 0.1, step.dd_obs = 1.0;
  for (int k = 1; k <= 5; ++k) loc.update(FrameInput{0.1 * k, step, {}, std::nullopt});
  const StampedPath before = loc.onlinePath();
  ASSERT_EQ(before.size(), 6u);
  loc.relocalizeGlobal(0.5, 3000);
  EXPECT_TRUE(loc.globalPhase());
  EXPECT_EQ(loc.filter().particles().size(), 3000u);
  for (int k = 6; k <= 8; ++k) loc.update(FrameInput{0.1 * k, step, {}, std::nullopt});
  const StampedPath online = loc.onlinePath(), smoothed = loc.smoothedPath();
  ASSERT_EQ(online.size(), 9u);  // frames 0-5 as they were, then 6-8
  for (std::size_t i = 0; i < before.size(); ++i) {
    EXPECT_EQ(online[i].first, before[i].first);
    EXPECT_EQ(online[i].second.x, before[i].second.x);
  }
  ASSERT_EQ(smoothed.size(), 9u);  // the lineage up to the relocalization, then the new one's
  for (std::size_t i = 1; i < smoothed.size(); ++i) EXPECT_GT(smoothed[i].first, smoothed[i - 1].first);
  EXPECT_NEAR(smoothed[3].second.x, world.road_x[1] + 3.0, 0.5);  // 1 m per frame east, before the jump
}
