#pragma once
/// @file
/// Reads pf_localizer's parameters (config/pf_localizer.yaml) from its private NodeHandle.

#include <ros/ros.h>

#include "satloc/ros/pf_localizer.h"

namespace satloc {

/// Fills `params` from ~parameters (missing ones keep their defaults).
/// @throws std::runtime_error naming the first parameter that is out of range, or a ~map whose
/// map.yaml cannot be read.
void readPfLocalizerParams(const ros::NodeHandle& pnh, PfLocalizerParams* params);

}  // namespace satloc
