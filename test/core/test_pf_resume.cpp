// Known-answer tests of the saved pose and the resume of a restarted filter (issue 11,
// part 4): the file round trip, garbage refused with the field named, the pose carried
// across the gap by VO or dead-reckoned, and the covariance inflated by the age.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Eigenvalues>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "satloc/pf/localizer.h"
#include "satloc/pf/saved_pose.h"

using namespace satloc::pf;

namespace {

constexpr double kPi = 3.14159265358979323846;

SavedPose example() {
  SavedPose s;
  s.stamp = 1600000010.1;
  s.pose = {10.0, 20.0, kPi / 2};
  s.cov = Eigen::Vector3d(1.0, 1.0, 0.01).asDiagonal();
  s.cov(0, 1) = s.cov(1, 0) = 0.25;
  s.speed_mps = 5.0;
  s.odom = Pose2{5.0, 0.0, 0.0};
  return s;
}

std::string errorOf(const std::string& text) {
  try {
    parseSavedPose(text);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(PfSavedPose, FormatAndParseRoundTripExactly) {
  const SavedPose s = example();
  const SavedPose r = parseSavedPose(formatSavedPose(s));
  EXPECT_EQ(r.stamp, s.stamp);
  EXPECT_EQ(r.pose.x, s.pose.x);
  EXPECT_EQ(r.pose.theta, s.pose.theta);
  EXPECT_EQ(r.cov, s.cov);
  EXPECT_EQ(r.speed_mps, s.speed_mps);
  ASSERT_TRUE(r.odom.has_value());
  EXPECT_EQ(r.odom->x, 5.0);
  SavedPose no_odom = s;
  no_odom.odom.reset();
  EXPECT_FALSE(parseSavedPose(formatSavedPose(no_odom)).odom.has_value());
}

TEST(PfSavedPose, FileIsWrittenAtomicallyAndReadBack) {
  const std::string path = testing::TempDir() + "/pf_saved_pose_test.yaml";
  writeSavedPoseAtomic(path, example());
  EXPECT_EQ(readSavedPose(path).pose.y, 20.0);
  std::ifstream tmp(path + ".tmp." + std::to_string(::getpid()));
  EXPECT_FALSE(tmp.good()) << "the temporary file was left behind";
  std::remove(path.c_str());
  try {
    readSavedPose(path);
    FAIL() << "a missing file was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(PfSavedPose, GarbageIsRefusedNamingTheField) {
  const std::string good = formatSavedPose(example());
  EXPECT_EQ(errorOf(good), "");
  std::string bad = good;
  bad.replace(bad.find("x: 10"), 5, "x: abc");
  EXPECT_NE(errorOf(bad).find("'x'"), std::string::npos) << errorOf(bad);
  EXPECT_NE(errorOf("stamp: 1\nx: 0\ny: 0\nyaw: 0\nspeed: 1\n").find("covariance"), std::string::npos);
  EXPECT_NE(errorOf("stamp: 1\nx: 0\ny: 0\nyaw: 0\nspeed: 1\ncovariance: [1, 0, 0]\n").find("9 numbers"),
            std::string::npos);
  // Symmetric but not positive definite.
  EXPECT_NE(errorOf("stamp: 1\nx: 0\ny: 0\nyaw: 0\nspeed: 1\ncovariance: [1, 0, 0, 0, -1, 0, 0, 0, 1]\n")
                .find("positive definite"),
            std::string::npos);
  EXPECT_NE(errorOf("stamp: 1\nx: .nan\ny: 0\nyaw: 0\nspeed: 1\ncovariance: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n")
                .find("finite"),
            std::string::npos);
  EXPECT_NE(errorOf("stamp: 1\nx: 0\ny: 0\nyaw: 0\nspeed: -3\ncovariance: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n")
                .find("speed"),
            std::string::npos);
  EXPECT_NE(errorOf(std::string("\x01\xff{[: \x7f", 7)), "");
  EXPECT_NE(errorOf("- 1\n- 2\n").find("mapping"), std::string::npos);
}

TEST(PfResume, CarriedAcrossTheGapByVoAndInflatedByTheAge) {
  const SavedPose s = example();
  ResumeParams p;  // 1 m/s and 0.05 rad/s of growth
  // VO moved the car 10 m forward in 2 s: heading north, from (10, 20) to (10, 30).
  const ResumeStart r = resumeStart(s, s.stamp + 2.0, Pose2{15.0, 0.0, 0.0}, p);
  EXPECT_TRUE(r.by_odom);
  EXPECT_NEAR(r.age_s, 2.0, 1e-6);
  EXPECT_NEAR(r.moved_m, 10.0, 1e-9);
  EXPECT_NEAR(r.mean.x, 10.0, 1e-9);
  EXPECT_NEAR(r.mean.y, 30.0, 1e-9);
  EXPECT_NEAR(r.mean.theta, kPi / 2, 1e-9);
  // 1 + (1 m/s * 2 s)^2 + 0.01 rad^2 * (10 m)^2 = 6; the heading 0.01 + (0.05 * 2)^2 = 0.02.
  EXPECT_NEAR(r.cov(0, 0), 6.0, 1e-6);
  EXPECT_NEAR(r.cov(1, 1), 6.0, 1e-6);
  EXPECT_NEAR(r.cov(2, 2), 0.02, 1e-9);
  EXPECT_NEAR(r.cov(0, 1), 0.25, 1e-12);
  EXPECT_EQ(r.speed_mps, 5.0);
}

TEST(PfResume, DeadReckonedWithoutVoOrWhenVoRestarted) {
  SavedPose s = example();
  ResumeParams p;
  for (const auto& odom_now : {std::optional<Pose2>(), std::optional<Pose2>(Pose2{1000.0, 0.0, 0.0})}) {
    const ResumeStart r = resumeStart(s, s.stamp + 2.0, odom_now, p);
    EXPECT_FALSE(r.by_odom);
    EXPECT_NEAR(r.moved_m, 10.0, 1e-9);  // 5 m/s for 2 s along the saved heading
    EXPECT_NEAR(r.mean.x, 10.0, 1e-9);
    EXPECT_NEAR(r.mean.y, 30.0, 1e-9);
    // 1 + (2 m)^2 + (0.25 * 10 m)^2 + 0.01 * 10^2 = 12.25
    EXPECT_NEAR(r.cov(0, 0), 12.25, 1e-6);
  }
}

TEST(PfResume, TooOldOrFromAnotherRunIsRefused) {
  const SavedPose s = example();
  ResumeParams p;
  p.max_age_s = 30.0;
  EXPECT_NO_THROW(resumeStart(s, s.stamp + 29.0, std::nullopt, p));
  try {
    resumeStart(s, s.stamp + 31.0, std::nullopt, p);
    FAIL() << "a 31 s old pose was used";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("31.0 s old"), std::string::npos) << e.what();
  }
  try {
    resumeStart(s, s.stamp - 5.0, std::nullopt, p);
    FAIL() << "a pose from the future was used";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("another run"), std::string::npos) << e.what();
  }
}

TEST(PfResume, SnapshotOfAKnownStartAndTheResumedCloud) {
  LocalizerParams lp;
  Localizer loc(lp);
  const Eigen::Matrix3d cov = Eigen::Vector3d(0.04, 0.04, 1e-4).asDiagonal();
  loc.initKnown(100.0, Pose2{3.0, -4.0, 0.5}, cov, 7.0, 4000);
  const SavedPose s = snapshot(loc);
  EXPECT_EQ(s.stamp, 100.0);
  EXPECT_NEAR(s.pose.x, 3.0, 0.05);
  EXPECT_NEAR(s.pose.y, -4.0, 0.05);
  EXPECT_NEAR(s.pose.theta, 0.5, 0.01);
  EXPECT_NEAR(s.speed_mps, 7.0, 1e-9);
  EXPECT_NO_THROW(validate(s));
  // The successor: 3 s later, dead-reckoned, its cloud spread as the inflated covariance says.
  const ResumeStart r = resumeStart(s, 103.0, std::nullopt, ResumeParams{});
  Localizer next(lp);
  next.initKnown(103.0, r.mean, r.cov, r.speed_mps, 4000);
  EXPECT_NEAR(next.cloudSigma(), std::sqrt(r.cov.topLeftCorner<2, 2>().eigenvalues().real().maxCoeff()),
              0.1 * std::sqrt(r.cov(0, 0)));
  EXPECT_NEAR(next.online().x, 3.0 + 21.0 * std::cos(0.5), 3.0);
  EXPECT_NEAR(next.online().y, -4.0 + 21.0 * std::sin(0.5), 3.0);
}
