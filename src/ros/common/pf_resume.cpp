#include "satloc/ros/pf_resume.h"

#include <xmlrpcpp/XmlRpcValue.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <stdexcept>

namespace satloc {
namespace {

const char* const kParam = "saved_pose";

XmlRpc::XmlRpcValue list(std::initializer_list<double> values) {
  XmlRpc::XmlRpcValue v;
  v.setSize(static_cast<int>(values.size()));
  int i = 0;
  for (const double x : values) v[i++] = x;
  return v;
}

/// The parameter's value as YAML, so that pf::parseSavedPose validates both sources alike.
YAML::Node toYaml(XmlRpc::XmlRpcValue& v) {
  switch (v.getType()) {
    case XmlRpc::XmlRpcValue::TypeDouble: return YAML::Node(static_cast<double>(v));
    case XmlRpc::XmlRpcValue::TypeInt: return YAML::Node(static_cast<int>(v));
    case XmlRpc::XmlRpcValue::TypeBoolean: return YAML::Node(static_cast<bool>(v));
    case XmlRpc::XmlRpcValue::TypeString: return YAML::Node(static_cast<std::string>(v));
    case XmlRpc::XmlRpcValue::TypeArray: {
      YAML::Node seq(YAML::NodeType::Sequence);
      for (int i = 0; i < v.size(); ++i) seq.push_back(toYaml(v[i]));
      return seq;
    }
    case XmlRpc::XmlRpcValue::TypeStruct: {
      YAML::Node map(YAML::NodeType::Map);
      for (auto& [key, value] : v) map[key] = toYaml(value);
      return map;
    }
    default: return YAML::Node(std::string("(unsupported value)"));
  }
}

}  // namespace

std::string savedPoseFile(const std::string& output_dir) {
  return output_dir.empty() ? "" : (std::filesystem::path(output_dir) / "pf_saved_pose.yaml").string();
}

std::string storeSavedPose(const ros::NodeHandle& pnh, const std::string& output_dir, const pf::SavedPose& s) {
  XmlRpc::XmlRpcValue v;
  v["stamp"] = s.stamp;
  v["x"] = s.pose.x;
  v["y"] = s.pose.y;
  v["yaw"] = s.pose.theta;
  const Eigen::Matrix3d& c = s.cov;
  v["covariance"] = list({c(0, 0), c(0, 1), c(0, 2), c(1, 0), c(1, 1), c(1, 2), c(2, 0), c(2, 1), c(2, 2)});
  v["speed"] = s.speed_mps;
  if (s.odom) v["odom"] = list({s.odom->x, s.odom->y, s.odom->theta});
  pnh.setParam(kParam, v);
  if (output_dir.empty()) return "";
  try {
    std::filesystem::create_directories(output_dir);
    pf::writeSavedPoseAtomic(savedPoseFile(output_dir), s);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

std::optional<LoadedPose> loadSavedPose(const ros::NodeHandle& pnh, const std::string& file,
                                        std::vector<std::string>* warnings) {
  std::optional<LoadedPose> best;
  auto offer = [&best](const pf::SavedPose& pose, const std::string& source, bool this_session) {
    if (!best || pose.stamp > best->pose.stamp) best = LoadedPose{pose, source, this_session};
  };
  XmlRpc::XmlRpcValue value;
  const std::string param = "parameter " + pnh.resolveName(kParam);
  if (pnh.getParam(kParam, value)) {
    try {
      offer(pf::parseSavedPose(YAML::Dump(toYaml(value))), param, true);
    } catch (const std::exception& e) {
      warnings->push_back(param + " is unusable: " + e.what());
    }
  }
  if (!file.empty() && std::filesystem::exists(file)) {
    try {
      offer(pf::readSavedPose(file), file, false);
    } catch (const std::exception& e) {
      warnings->push_back(std::string("saved pose file ") + e.what());
    }
  }
  return best;
}

}  // namespace satloc
