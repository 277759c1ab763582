// The speckle filter by union-find over runs (satloc/stereo/speckles.h).
#include "satloc/stereo/speckles.h"

#include <cstdlib>

namespace satloc::stereo {
namespace {

int32_t findRoot(std::vector<int32_t>& parent, int32_t a) {
  while (parent[static_cast<size_t>(a)] != a) {
    const int32_t up = parent[static_cast<size_t>(parent[static_cast<size_t>(a)])];
    parent[static_cast<size_t>(a)] = up;  // path halving
    a = up;
  }
  return a;
}

/// Runs of row y: valid pixels whose left neighbour is within max_diff join its run.
void labelRuns(const int16_t* d, int cols, int y, int16_t invalid, int max_diff, int32_t* ids,
               SpeckleWorkspace* ws) {
  int x = 0;
  while (x < cols) {
    if (d[x] == invalid) {
      ids[x++] = -1;
      continue;
    }
    const auto id = static_cast<int32_t>(ws->parent.size());
    const int first = x;
    ids[x++] = id;
    while (x < cols && d[x] != invalid && std::abs(d[x] - d[x - 1]) <= max_diff) ids[x++] = id;
    ws->parent.push_back(id);
    ws->pixels.push_back(x - first);
    ws->row.push_back(y);
    ws->begin.push_back(first);
    ws->end.push_back(x);
  }
}

/// Joins the runs of a row with those above them where two pixels one above the other are
/// within max_diff.
void joinRows(const int16_t* d, const int16_t* above, const int32_t* ids, const int32_t* above_ids, int cols,
              int max_diff, std::vector<int32_t>* parent) {
  int32_t last_a = -1, last_b = -1;  // the pair joined last: along two runs, every column repeats it
  for (int x = 0; x < cols; ++x) {
    const int32_t a = ids[x], b = above_ids[x];
    if (a < 0 || b < 0 || (a == last_a && b == last_b) || std::abs(d[x] - above[x]) > max_diff) continue;
    last_a = a;
    last_b = b;
    const int32_t ra = findRoot(*parent, a), rb = findRoot(*parent, b);
    if (ra != rb) (*parent)[static_cast<size_t>(ra < rb ? rb : ra)] = ra < rb ? ra : rb;
  }
}

}  // namespace

void removeSpeckles(cv::Mat& disp16, int16_t invalid, int max_size, int max_diff, SpeckleWorkspace* ws) {
  CV_Assert(disp16.type() == CV_16SC1 && ws != nullptr);
  if (max_size <= 0 || disp16.empty()) return;
  const int rows = disp16.rows, cols = disp16.cols;
  ws->parent.clear();
  ws->pixels.clear();
  ws->row.clear();
  ws->begin.clear();
  ws->end.clear();
  for (auto& ids : ws->run_of) ids.resize(static_cast<size_t>(cols));
  for (int y = 0; y < rows; ++y) {
    int32_t* ids = ws->run_of[y & 1].data();
    const int16_t* d = disp16.ptr<int16_t>(y);
    labelRuns(d, cols, y, invalid, max_diff, ids, ws);
    if (y > 0) {
      joinRows(d, disp16.ptr<int16_t>(y - 1), ids, ws->run_of[(y - 1) & 1].data(), cols, max_diff, &ws->parent);
    }
  }
  // A root has the smallest run id of its region, and only non-roots are added to roots:
  // one pass in id order leaves each region's pixel count at its root.
  const auto runs = static_cast<int32_t>(ws->parent.size());
  for (int32_t r = 0; r < runs; ++r) {
    const int32_t root = findRoot(ws->parent, r);
    if (root != r) ws->pixels[static_cast<size_t>(root)] += ws->pixels[static_cast<size_t>(r)];
  }
  for (int32_t r = 0; r < runs; ++r) {
    if (ws->pixels[static_cast<size_t>(findRoot(ws->parent, r))] > max_size) continue;
    int16_t* d = disp16.ptr<int16_t>(ws->row[static_cast<size_t>(r)]);
    for (int x = ws->begin[static_cast<size_t>(r)]; x < ws->end[static_cast<size_t>(r)]; ++x) d[x] = invalid;
  }
}

}  // namespace satloc::stereo
