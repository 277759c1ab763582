#pragma once
/// @file
/// TUM trajectory files ("t x y z qx qy qz qw", DESIGN §4), written atomically.

#include <string>
#include <utility>
#include <vector>

#include "satloc/pf/motion.h"

namespace satloc::pf {

/// Writes (stamp, planar pose) rows as TUM (z = 0, yaw-only quaternion) to a temporary file
/// in the same folder, then renames it over `path`, so readers never see half a file.
/// @throws std::runtime_error naming the file if it cannot be written.
void writeTumAtomic(const std::string& path, const std::vector<std::pair<double, Pose2>>& rows);

/// Writes text to path through a temporary file and a rename, so a reader never sees half of
/// it. @throws std::runtime_error naming the file that could not be written or renamed.
void writeFileAtomic(const std::string& path, const std::string& text);

}  // namespace satloc::pf
