#include "satloc/mapping/cloud_io.h"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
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

size_t exportedCount(const CloudMap& map) {
  size_t n = 0;
  map.forEachCell([&n](int64_t, int64_t, const MapPoint*, int k) { n += static_cast<size_t>(k); });
  return n;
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
    writePlyBody(out, exportedCount(map), [&map](const auto& f) { map.forEach(f); });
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
    const size_t n = exportedCount(map);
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

GridFileStats writeGridPly(const std::string& path, const CloudMap& map) {
  constexpr int kSide = CloudMap::kTileSide;
  struct TileRecord {
    int32_t tx, ty;
    float z0;
    uint32_t clusters;
    std::array<uint32_t, kSide> rows;  // occupied cells, bit c of row r
  };
  // Pass 1: the tiles, in forEachCell's order (each tile's cells come together).
  std::vector<TileRecord> tiles;
  map.forEachCell([&tiles](int64_t cx, int64_t cy, const MapPoint* c, int n) {
    const int32_t tx = static_cast<int32_t>(std::floor(static_cast<double>(cx) / kSide));
    const int32_t ty = static_cast<int32_t>(std::floor(static_cast<double>(cy) / kSide));
    if (tiles.empty() || tiles.back().tx != tx || tiles.back().ty != ty)
      tiles.push_back({tx, ty, std::numeric_limits<float>::infinity(), 0, {}});
    TileRecord& t = tiles.back();
    for (int i = 0; i < n; ++i) t.z0 = std::min(t.z0, c[i].xyz.z());
    t.clusters += static_cast<uint32_t>(n);
    if (n > 0) t.rows[cy - int64_t{ty} * kSide] |= 1u << (cx - int64_t{tx} * kSide);
  });
  GridFileStats stats;
  stats.tiles = tiles.size();
  for (const TileRecord& t : tiles) stats.clusters += t.clusters;
  stats.bytes = writeStream(path, [&](std::ostream& out) {
    char cell[64];
    std::snprintf(cell, sizeof(cell), "%.9g", map.params().cell_size);
    out << "ply\nformat binary_little_endian 1.0\n"
        << "comment satloc grid map (frame: map, metres): cells of cell_size m in tiles of " << kSide << " x " << kSide << "\n"
        << "comment tile: bit c of row r set = cell (column tx*" << kSide << " + c, row ty*" << kSide
        << " + r) occupied; x, y = (column, row + 0.5) * cell_size\n"
        << "comment cluster: a tile's clusters follow in the order of its occupied cells (row-major); "
        << "dzf = dz << 1 | first of its cell; z = the tile's z0 + dz / 1000; count saturates at 255\n"
        << "obj_info cell_size " << cell << "\n"
        << "element tile " << tiles.size() << "\nproperty int tx\nproperty int ty\nproperty float z0\nproperty uint clusters\n";
    for (int r = 0; r < kSide; ++r) out << "property uint row" << r << "\n";
    out << "element cluster " << stats.clusters << "\nproperty ushort dzf\n"
        << "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar count\nend_header\n";
    for (const TileRecord& t : tiles) {
      put(out, t.tx);
      put(out, t.ty);
      put(out, t.z0);
      put(out, t.clusters);
      for (uint32_t row : t.rows) put(out, row);
    }
    size_t tile = 0;
    uint32_t left = tiles.empty() ? 0 : tiles[0].clusters;
    map.forEachCell([&](int64_t, int64_t, const MapPoint* c, int n) {
      if (n == 0) return;
      while (left == 0) left = tiles[++tile].clusters;
      const TileRecord& t = tiles[tile];
      for (int i = 0; i < n; ++i) {
        const double dz = std::round((c[i].xyz.z() - t.z0) * 1000.0);
        if (dz > 32767.0) ++stats.clamped;
        put(out, static_cast<uint16_t>(static_cast<uint16_t>(std::min(dz, 32767.0)) << 1 | (i == 0 ? 1 : 0)));
        out.write(reinterpret_cast<const char*>(&c[i].rgb[0]), 3);
        put(out, static_cast<uint8_t>(std::min<uint32_t>(c[i].count, 255)));
      }
      left -= static_cast<uint32_t>(n);
    });
  });
  return stats;
}

std::vector<MapPoint> readGridPly(const std::string& path, double* cell_size) {
  constexpr int kSide = CloudMap::kTileSide;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw MappingError(path + ": cannot open");
  std::string line, expected_header;
  size_t n_tiles = 0, n_clusters = 0;
  double cell = 0.0;
  bool have_tiles = false, have_clusters = false;
  if (!std::getline(in, line) || line != "ply") throw MappingError(path + ": not a PLY file");
  while (std::getline(in, line) && line != "end_header") {
    std::istringstream words(line);
    std::string key, name;
    words >> key;
    if (key == "format" && line != "format binary_little_endian 1.0")
      throw MappingError(path + ": only binary_little_endian PLY is supported");
    if (key == "obj_info") {
      words >> name;
      if (name == "cell_size") words >> cell;
    } else if (key == "element") {
      words >> name;
      if (name == "tile") words >> n_tiles, have_tiles = true;
      else if (name == "cluster") words >> n_clusters, have_clusters = true;
      else throw MappingError(path + ": unexpected element '" + name + "' (not a satloc grid map)");
    } else if (key == "property") {
      expected_header += line + "\n";
    }
  }
  std::string layout = "property int tx\nproperty int ty\nproperty float z0\nproperty uint clusters\n";
  for (int r = 0; r < kSide; ++r) layout += "property uint row" + std::to_string(r) + "\n";
  layout += "property ushort dzf\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar count\n";
  if (line != "end_header") throw MappingError(path + ": no end_header");
  if (!have_tiles || !have_clusters || expected_header != layout)
    throw MappingError(path + ": not a satloc grid map (tile and cluster elements with the grid layout)");
  if (!(cell > 0.0)) throw MappingError(path + ": no positive 'obj_info cell_size'");
  std::vector<std::array<char, kGridTileBytes>> tiles(n_tiles);
  for (size_t i = 0; i < n_tiles; ++i)
    if (!in.read(tiles[i].data(), kGridTileBytes)) throw MappingError(path + ": truncated in tile " + std::to_string(i));
  std::vector<MapPoint> points;
  points.reserve(n_clusters);
  char record[kGridClusterBytes];
  for (size_t t = 0; t < n_tiles; ++t) {
    int32_t tx, ty;
    float z0;
    uint32_t k;
    std::array<uint32_t, kSide> rows;
    std::memcpy(&tx, &tiles[t][0], 4);
    std::memcpy(&ty, &tiles[t][4], 4);
    std::memcpy(&z0, &tiles[t][8], 4);
    std::memcpy(&k, &tiles[t][12], 4);
    std::memcpy(rows.data(), &tiles[t][16], 128);
    if (points.size() + k > n_clusters) throw MappingError(path + ": the tiles hold more clusters than declared");
    int local = -1;  // the current cell: the occupied cells in row-major order
    for (uint32_t j = 0; j < k; ++j) {
      if (!in.read(record, kGridClusterBytes))
        throw MappingError(path + ": truncated after " + std::to_string(points.size()) + " of " +
                           std::to_string(n_clusters) + " clusters");
      uint16_t dzf;
      std::memcpy(&dzf, record, 2);
      if (dzf & 1u) {
        do ++local;
        while (local < kSide * kSide && !(rows[local / kSide] >> (local % kSide) & 1u));
      }
      if (local < 0 || local >= kSide * kSide)
        throw MappingError(path + ": tile " + std::to_string(t) + " has more cells in its clusters than occupied");
      MapPoint p;
      p.xyz = Eigen::Vector3f(static_cast<float>((int64_t{tx} * kSide + local % kSide + 0.5) * cell),
                              static_cast<float>((int64_t{ty} * kSide + local / kSide + 0.5) * cell),
                              static_cast<float>(z0 + (dzf >> 1) / 1000.0));
      p.rgb = cv::Vec3b(uchar(record[2]), uchar(record[3]), uchar(record[4]));
      p.count = uchar(record[5]);
      points.push_back(p);
    }
  }
  if (points.size() != n_clusters) throw MappingError(path + ": the tiles hold fewer clusters than declared");
  if (cell_size) *cell_size = cell;
  return points;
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
