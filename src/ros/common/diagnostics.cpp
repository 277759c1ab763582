#include "satloc/ros/diagnostics.h"

namespace satloc {

diagnostic_msgs::KeyValue kv(const std::string& key, const std::string& value) {
  diagnostic_msgs::KeyValue k;
  k.key = key;
  k.value = value;
  return k;
}

}  // namespace satloc
