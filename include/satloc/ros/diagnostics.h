#pragma once
/// @file
/// Small helpers for the nodes' diagnostic_msgs outputs (vo/info, pf/info).

#include <diagnostic_msgs/KeyValue.h>
#include <string>

namespace satloc {

/// One key/value entry of a DiagnosticStatus.
diagnostic_msgs::KeyValue kv(const std::string& key, const std::string& value);

}  // namespace satloc
