#pragma once
/// @file
/// Where pf_localizer keeps its last saved pose (pf::SavedPose) for a respawned successor:
/// on the parameter server as ~saved_pose, and in ~output_dir/pf_saved_pose.yaml.
/// - The parameter server outlives the node (a kill -9 and a respawn find it there, as amcl's
///   ~initial_pose_*), and one setParam of the whole record is atomic on the master.
/// - The file outlives the master too (a restarted launch, a rebooted machine); it is
///   written to a temporary file and renamed, so a kill mid-write leaves the previous one.
/// A successor takes the newer valid one of the two.

#include <ros/ros.h>

#include <optional>
#include <string>
#include <vector>

#include "satloc/pf/saved_pose.h"

namespace satloc {

/// The file that ~output_dir keeps the saved pose in ("" without an output_dir).
std::string savedPoseFile(const std::string& output_dir);

/// Sets ~saved_pose to the record (one call, so a reader never sees half of it) and, with an
/// output_dir, writes savedPoseFile(output_dir) atomically. Returns "" or what failed.
std::string storeSavedPose(const ros::NodeHandle& pnh, const std::string& output_dir, const pf::SavedPose& saved);

struct LoadedPose {
  pf::SavedPose pose;
  std::string source;  ///< "parameter ~saved_pose" or the file's path
  /// From the parameter server: saved by an earlier process of this node under the same master
  /// (a respawn), not left in output_dir by another run.
  bool this_session = false;
};

/// The newest valid saved pose of ~saved_pose and `file` (may be ""), if any; each one that
/// is present but unusable adds a message naming its source and the fault to `warnings`.
std::optional<LoadedPose> loadSavedPose(const ros::NodeHandle& pnh, const std::string& file,
                                        std::vector<std::string>* warnings);

}  // namespace satloc
