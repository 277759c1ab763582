#include "satloc/pf/trajectory_io.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

namespace satloc::pf {

void writeFileAtomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp);
    out << text;
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      throw std::runtime_error("cannot write " + tmp);
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot rename " + tmp + " to " + path);
  }
}

void writeTumAtomic(const std::string& path, const std::vector<std::pair<double, Pose2>>& rows) {
  std::string text;
  char line[256];
  for (const auto& [stamp, pose] : rows) {
    std::snprintf(line, sizeof(line), "%.6f %.6f %.6f 0.000000 0.000000000 0.000000000 %.9f %.9f\n", stamp,
                  pose.x, pose.y, std::sin(0.5 * pose.theta), std::cos(0.5 * pose.theta));
    text += line;
  }
  writeFileAtomic(path, text);
}

}  // namespace satloc::pf
