#pragma once
/// @file
/// Files of the merged map: binary little-endian PLY and PCD, written atomically (a
/// temporary file in the same folder, then a rename), and a PLY reader.
///
/// Both formats hold per point x, y, z (float32, m, map), the colour and the merge count:
/// PLY as `uchar red, green, blue` and `uint count`; PCD as `rgb` (uint32 0x00RRGGBB, PCL's
/// packing) and `count` (uint32). They are written here, streaming from the map, rather
/// than through PCL's writers, which need a whole pcl::PointCloud copy of the map (48 bytes
/// a point, padded) and so would double the peak memory on a large drive.

#include <functional>
#include <string>
#include <vector>

#include "satloc/mapping/cloud_map.h"

namespace satloc::mapping {

/// Bytes of one point in the files written here (12 position + 3 colour + 4 count for PLY).
constexpr size_t kPlyPointBytes = 19;

/// Writes `map` as binary PLY to `path`; returns the file's size in bytes. Throws
/// MappingError naming the file if it cannot be written.
size_t writePly(const std::string& path, const CloudMap& map);
/// The same for a list of points.
size_t writePly(const std::string& path, const std::vector<MapPoint>& points);

/// Writes `map` as binary PCD (v0.7) to `path`; returns the file's size in bytes.
size_t writePcd(const std::string& path, const CloudMap& map);

/// Reads a binary little-endian PLY with float x, y, z vertex properties and optional
/// uchar red, green, blue and uint/int count (other scalar properties are skipped).
/// Throws MappingError naming the file and what is wrong.
std::vector<MapPoint> readPly(const std::string& path);

/// Writes a file atomically: `write` fills the temporary path given to it, which is then
/// renamed over `path`. Throws MappingError naming the file if anything fails (the
/// temporary file is removed).
void writeAtomically(const std::string& path, const std::function<void(const std::string& tmp)>& write);

}  // namespace satloc::mapping
