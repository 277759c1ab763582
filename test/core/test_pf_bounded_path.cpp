// pf/path's bound (include/satloc/pf/bounded_path.h): a drive of any length stays within
// path_max_poses at one even spacing, the first pose stays and the newest is always the last.
#include <gtest/gtest.h>

#include <vector>

#include "satloc/pf/bounded_path.h"

namespace satloc::pf {
namespace {

TEST(BoundedPath, NoBoundKeepsEveryPose) {
  BoundedPath<int> path;
  for (int i = 0; i < 1000; ++i) path.append(i);
  ASSERT_EQ(path.poses().size(), 1000u);
  EXPECT_EQ(path.poses().back(), 999);
  EXPECT_EQ(path.stride(), 1u);
}

TEST(BoundedPath, BelowTheBoundNothingIsThinned) {
  BoundedPath<int> path(100);
  for (int i = 0; i < 100; ++i) path.append(i);
  ASSERT_EQ(path.poses().size(), 100u);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(path.poses()[i], i);
}

TEST(BoundedPath, OneOverTheBoundKeepsEverySecondAndTheNewest) {
  BoundedPath<int> path(10);
  for (int i = 0; i < 11; ++i) path.append(i);
  EXPECT_EQ(path.poses(), (std::vector<int>{0, 2, 4, 6, 8, 10}));
  path.append(11);  // off the stride: the newest only, replaced by the next
  EXPECT_EQ(path.poses(), (std::vector<int>{0, 2, 4, 6, 8, 10, 11}));
  path.append(12);
  EXPECT_EQ(path.poses(), (std::vector<int>{0, 2, 4, 6, 8, 10, 12}));
}

TEST(BoundedPath, AnHourAtTenHertzStaysBoundedAndEven) {
  const std::size_t bound = 1000;
  BoundedPath<int> path(bound);
  for (int i = 0; i < 36000; ++i) {
    path.append(i);
    ASSERT_LE(path.poses().size(), bound);
    ASSERT_EQ(path.poses().back(), i);
  }
  const std::vector<int>& p = path.poses();
  EXPECT_EQ(p.front(), 0);
  EXPECT_GE(p.size(), bound / 2);
  const int stride = static_cast<int>(path.stride());
  EXPECT_EQ(stride, 64);  // 36000 / 64 = 563 poses: between half the bound and the bound
  for (std::size_t k = 0; k + 2 < p.size(); ++k) EXPECT_EQ(p[k + 1] - p[k], stride) << k;
  EXPECT_LE(p.back() - p[p.size() - 2], stride);
}

TEST(BoundedPath, ReplaceLastAndClear) {
  BoundedPath<int> path(4);
  path.replaceLast(7);  // on an empty path: the first pose
  path.append(8);
  path.replaceLast(9);
  EXPECT_EQ(path.poses(), (std::vector<int>{7, 9}));
  for (int i = 0; i < 10; ++i) path.append(i);
  path.clear();
  EXPECT_TRUE(path.poses().empty());
  EXPECT_EQ(path.stride(), 1u);
  path.append(1);
  path.append(2);
  EXPECT_EQ(path.poses(), (std::vector<int>{1, 2}));
}

}  // namespace
}  // namespace satloc::pf
