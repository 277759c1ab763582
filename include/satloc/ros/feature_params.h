#pragma once
/// @file
/// Reads the on-road feature operator's parameters (config/features.yaml), which
/// map_server and topview_builder share so that their features are cut alike.

#include <ros/node_handle.h>

#include "satloc/maps/layers.h"

namespace satloc {

/// Reads `features/*` below `nh` into `params` (keys absent keep their defaults).
/// @throws std::runtime_error naming the parameter for a bad mode or a value out of range.
void readFeatureParams(const ros::NodeHandle& nh, maps::FeatureParams* params);

}  // namespace satloc
