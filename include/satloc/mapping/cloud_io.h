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

/// What writeGridPly() wrote.
struct GridFileStats {
  size_t bytes = 0;     ///< the file's size
  size_t tiles = 0;     ///< tile records (kGridTileBytes each)
  size_t clusters = 0;  ///< cluster records (kGridClusterBytes each)
  size_t clamped = 0;   ///< clusters more than 32.767 m above their tile's lowest: z clamped
};

/// Bytes of one tile in the grid file: tile index (8), lowest z (4), cluster count (4) and
/// the tile's occupied cells (32 rows of 32 bits).
constexpr size_t kGridTileBytes = 16 + 128;
/// Bytes of one cluster in the grid file: z above the tile's lowest in mm (15 bits) and a
/// bit that marks the first cluster of a cell (2), colour (3), count saturated at 255 (1).
constexpr size_t kGridClusterBytes = 6;

/// Writes the map's exported clusters as a compact "grid map": a PLY file (binary little
/// endian, so any PLY parser reads it) with an element `tile` (int tx, ty; float z0; uint
/// clusters; uint row0..row31, bit c of row r set when cell (c, r) of the tile is
/// occupied) and an element `cluster` (ushort dzf, uchar red, green, blue, count), the cell
/// size in `obj_info cell_size`. A tile's clusters follow in the order of its occupied
/// cells (row-major); dzf = dz_mm << 1 | (1 for the first cluster of its cell). A cluster
/// stands at its cell's centre: the merge grid is the map's resolution, so x and y need no
/// float, and z is kept to the millimetre. 6 bytes a cluster against 19 in writePly's float
/// file. Throws MappingError naming the file.
GridFileStats writeGridPly(const std::string& path, const CloudMap& map);

/// Reads a file of writeGridPly(): clusters at their cell centres, z to the mm; the cell
/// size into `cell_size` if given. Throws MappingError naming the file and what is wrong.
std::vector<MapPoint> readGridPly(const std::string& path, double* cell_size = nullptr);

/// Reads a binary little-endian PLY with float x, y, z vertex properties and optional
/// uchar red, green, blue and uint/int count (other scalar properties are skipped).
/// Throws MappingError naming the file and what is wrong.
std::vector<MapPoint> readPly(const std::string& path);

/// Writes a file atomically: `write` fills the temporary path given to it, which is then
/// renamed over `path`. Throws MappingError naming the file if anything fails (the
/// temporary file is removed).
void writeAtomically(const std::string& path, const std::function<void(const std::string& tmp)>& write);

}  // namespace satloc::mapping
