#include "satloc/mapping/cloud_io.h"

#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace satloc::mapping {
namespace {

static_assert(sizeof(float) == 4, "PLY/PCD floats are 4 bytes");

template <typename T>
void put(std::ostream& out, T value) {
  out.write(reinterpret_cast<const char*>(&value), sizeof(T));  // x86-64: little-endian
}

void writePlyBody(std::ostream& out, size_t n, const std::function<void(const std::function<void(const MapPoint&)>&)>& each) {
  out << "ply\nformat binary_little_endian 1.0\ncomment satloc merged map (frame: map, metres)\n"
      << "element vertex " << n << "\nproperty float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uint count\nend_header\n";
  each([&out](const MapPoint& p) {
    put(out, p.xyz.x());
    put(out, p.xyz.y());
    put(out, p.xyz.z());
    out.write(reinterpret_cast<const char*>(&p.rgb[0]), 3);
    put(out, p.count);
  });
}

size_t writeStream(const std::string& path, const std::function<void(std::ostream&)>& body) {
  writeAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw MappingError("cannot open " + tmp + " for writing");
    body(out);
    out.flush();
    if (!out) throw MappingError("write to " + tmp + " failed (disk full?)");
  });
  return std::filesystem::file_size(path);
}

/// The byte size of a PLY scalar type, 0 if unknown.
size_t plyTypeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

struct PlyProperty {
  std::string name, type;
  size_t offset = 0;
};

}  // namespace

void writeAtomically(const std::string& path, const std::function<void(const std::string& tmp)>& write) {
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  try {
    write(tmp);
    std::filesystem::rename(tmp, path);
  } catch (const std::exception& e) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw MappingError("cannot write " + path + ": " + e.what());
  }
}

size_t writePly(const std::string& path, const CloudMap& map) {
  return writeStream(path, [&map](std::ostream& out) {
    writePlyBody(out, map.stats().clusters, [&map](const auto& f) { map.forEach(f); });
  });
}

size_t writePly(const std::string& path, const std::vector<MapPoint>& points) {
  return writeStream(path, [&points](std::ostream& out) {
    writePlyBody(out, points.size(), [&points](const auto& f) {
      for (const MapPoint& p : points) f(p);
    });
  });
}

size_t writePcd(const std::string& path, const CloudMap& map) {
  return writeStream(path, [&map](std::ostream& out) {
    const size_t n = map.stats().clusters;
    out << "# .PCD v0.7 - satloc merged map (frame: map, metres)\nVERSION 0.7\n"
        << "FIELDS x y z rgb count\nSIZE 4 4 4 4 4\nTYPE F F F U U\nCOUNT 1 1 1 1 1\n"
        << "WIDTH " << n << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << n << "\nDATA binary\n";
    map.forEach([&out](const MapPoint& p) {
      put(out, p.xyz.x());
      put(out, p.xyz.y());
      put(out, p.xyz.z());
      put(out, (uint32_t{p.rgb[0]} << 16) | (uint32_t{p.rgb[1]} << 8) | uint32_t{p.rgb[2]});
      put(out, p.count);
    });
  });
}

std::vector<MapPoint> readPly(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw MappingError(path + ": cannot open");
  std::string line;
  if (!std::getline(in, line) || line != "ply") throw MappingError(path + ": not a PLY file");
  size_t n = 0, stride = 0;
  bool in_vertex = false, binary_le = false, before_vertex = true;
  std::vector<PlyProperty> props;
  while (std::getline(in, line) && line != "end_header") {
    std::istringstream words(line);
    std::string key;
    words >> key;
    if (key == "format") {
      std::string f;
      words >> f;
      binary_le = f == "binary_little_endian";
    } else if (key == "element") {
      std::string name;
      words >> name;
      in_vertex = name == "vertex";
      if (in_vertex) {
        words >> n;
        before_vertex = false;
      } else if (before_vertex) {
        throw MappingError(path + ": element '" + name + "' before vertex is not supported");
      }
    } else if (key == "property" && in_vertex) {
      PlyProperty p;
      words >> p.type >> p.name;
      const size_t size = plyTypeSize(p.type);
      if (size == 0) throw MappingError(path + ": vertex property '" + p.name + "' has unsupported type " + p.type);
      p.offset = stride;
      stride += size;
      props.push_back(p);
    }
  }
  if (line != "end_header") throw MappingError(path + ": no end_header");
  if (!binary_le) throw MappingError(path + ": only binary_little_endian PLY is supported");
  auto find = [&](const std::string& name) -> const PlyProperty* {
    for (const auto& p : props)
      if (p.name == name) return &p;
    return nullptr;
  };
  const PlyProperty *x = find("x"), *y = find("y"), *z = find("z");
  if (!x || !y || !z || x->type.rfind("float", 0) != 0 || plyTypeSize(x->type) != 4 || plyTypeSize(y->type) != 4 ||
      plyTypeSize(z->type) != 4)
    throw MappingError(path + ": needs float x, y and z vertex properties");
  const PlyProperty *r = find("red"), *g = find("green"), *b = find("blue"), *count = find("count");
  std::vector<MapPoint> points(n);
  std::vector<char> record(stride);
  for (size_t i = 0; i < n; ++i) {
    if (!in.read(record.data(), static_cast<std::streamsize>(stride)))
      throw MappingError(path + ": truncated after " + std::to_string(i) + " of " + std::to_string(n) + " points");
    MapPoint& p = points[i];
    std::memcpy(&p.xyz[0], &record[x->offset], 4);
    std::memcpy(&p.xyz[1], &record[y->offset], 4);
    std::memcpy(&p.xyz[2], &record[z->offset], 4);
    if (r && g && b) p.rgb = cv::Vec3b(uchar(record[r->offset]), uchar(record[g->offset]), uchar(record[b->offset]));
    if (count && plyTypeSize(count->type) == 4) std::memcpy(&p.count, &record[count->offset], 4);
  }
  return points;
}

}  // namespace satloc::mapping
