#include "satloc/topview/top_view.h"

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace satloc::topview {
namespace {

void require(bool ok, const char* field, const std::string& why) {
  if (!ok) throw std::invalid_argument(std::string("top view parameter ") + field + ": " + why);
}

/// Cell index (row-major) of base_link (x, y) in `grid`, or -1 outside.
int cellIndex(const geo::GridGeometry& grid, double x, double y) {
  const double cx = (x - grid.origin.x()) / grid.resolution;
  const double cy = (y - grid.origin.y()) / grid.resolution;
  if (!(cx >= 0.0 && cy >= 0.0 && cx < grid.width && cy < grid.height)) return -1;
  const int col = static_cast<int>(cx);
  const int row = grid.height - 1 - static_cast<int>(cy);  // row 0 is the largest y
  return row * grid.width + col;
}

}  // namespace

void validate(const TopViewParams& p) {
  require(p.resolution > 0.0, "resolution", "must be > 0 m");
  require(p.forward_m > 0.0, "forward_m", "must be > 0 m");
  require(p.behind_m >= 0.0, "behind_m", "must be >= 0 m");
  require(p.lateral_m > 0.0, "lateral_m", "must be > 0 m");
  require(p.max_range_m > 0.0, "max_range_m", "must be > 0 m");
  require(p.max_width_m > 0.0, "max_width_m", "must be > 0 m");
  require(std::isfinite(p.above_camera_margin_m), "above_camera_margin_m", "must be finite");
  require(p.frames >= 1 && p.frames <= 100, "frames", "must be 1 to 100");
  require(p.decay > 0.0 && p.decay <= 1.0, "decay", "must be in (0, 1]");
  require(p.min_points >= 1, "min_points", "must be >= 1");
  const double cells = (p.forward_m + p.behind_m) * p.lateral_m / (p.resolution * p.resolution);
  require(cells <= 4e7, "resolution", "gives a grid of more than 4e7 cells");
}

geo::GridGeometry topViewGrid(const TopViewParams& p) {
  geo::GridGeometry grid;
  grid.resolution = p.resolution;
  grid.width = static_cast<int>(std::ceil((p.forward_m + p.behind_m) / p.resolution - 1e-9));
  grid.height = static_cast<int>(std::ceil(p.lateral_m / p.resolution - 1e-9));
  // base_link's origin sits on a cell corner, so the cells tile x and y symmetrically.
  grid.origin = Eigen::Vector2d(-std::round(p.behind_m / p.resolution) * p.resolution,
                                -(grid.height / 2) * p.resolution);
  return grid;
}

double TopView::coverageAhead(double ahead_m, double half_width_m) const {
  int total = 0, seen = 0;
  for (int r = 0; r < grid.height; ++r) {
    for (int c = 0; c < grid.width; ++c) {
      const Eigen::Vector2d xy = grid.pixelToMap(Eigen::Vector2d(c, r));
      if (xy.x() < 0.0 || xy.x() > ahead_m || std::abs(xy.y()) > half_width_m) continue;
      ++total;
      seen += known.at<uint8_t>(r, c) != 0;
    }
  }
  return total > 0 ? static_cast<double>(seen) / total : 0.0;
}

namespace {

/// Per-cell sums of one frame, kept together so that a point touches one cache line.
struct CellSum {
  int count = 0;
  float x = 0, y = 0, z = 0, b = 0, g = 0, r = 0;
  float low_z = std::numeric_limits<float>::infinity();
  cv::Vec3f low_bgr;
};

}  // namespace

namespace {

/// Sums a range of points into `sums` (cells of `grid`), counting what is dropped.
void sumPoints(const stereo::PointCloud& cloud, size_t begin, size_t end, const Eigen::Isometry3d& base_T_optical,
               const TopViewParams& p, const geo::GridGeometry& grid, std::vector<CellSum>* sums,
               DropCounts* dropped) {
  const float max_z = static_cast<float>(base_T_optical.translation().z() + p.above_camera_margin_m);
  const float max_range2 = static_cast<float>(p.max_range_m * p.max_range_m);
  const float max_width = static_cast<float>(p.max_width_m);
  const Eigen::Matrix3f R = base_T_optical.linear().cast<float>();
  const Eigen::Vector3f t = base_T_optical.translation().cast<float>();
  // This runs over every point of a dense cloud (about 4e5 at 1024x768): the cell index is
  // computed inline with multiplications, and the range test is on squares.
  const float inv_res = static_cast<float>(1.0 / grid.resolution);
  const float gx0 = static_cast<float>(grid.origin.x()), gy0 = static_cast<float>(grid.origin.y());
  for (size_t i = begin; i < end; ++i) {
    const cv::Point3f& q = cloud.xyz[i];
    if (!std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.z)) {
      ++dropped->invalid;
      continue;
    }
    const Eigen::Vector3f b = R * Eigen::Vector3f(q.x, q.y, q.z) + t;
    if (b.z() > max_z) {
      ++dropped->above_camera;
      continue;
    }
    const float cx = (b.x() - gx0) * inv_res, cy = (b.y() - gy0) * inv_res;
    if (b.x() * b.x() + b.y() * b.y() > max_range2 || std::abs(b.y()) > max_width ||
        !(cx >= 0.0f && cy >= 0.0f && cx < grid.width && cy < grid.height)) {
      ++dropped->out_of_range;
      continue;
    }
    ++dropped->kept;
    const int row = grid.height - 1 - static_cast<int>(cy);  // row 0 is the largest y
    CellSum& c = (*sums)[static_cast<size_t>(row) * grid.width + static_cast<int>(cx)];
    const cv::Vec3b& rgb = cloud.rgb[i];
    ++c.count;
    c.x += b.x();
    c.y += b.y();
    c.z += b.z();
    c.b += rgb[2];
    c.g += rgb[1];
    c.r += rgb[0];
    if (p.lowest_z && b.z() < c.low_z) {
      c.low_z = b.z();
      c.low_bgr = cv::Vec3f(rgb[2], rgb[1], rgb[0]);
    }
  }
}

void merge(const CellSum& from, CellSum* into) {
  into->count += from.count;
  into->x += from.x;
  into->y += from.y;
  into->z += from.z;
  into->b += from.b;
  into->g += from.g;
  into->r += from.r;
  if (from.low_z < into->low_z) {
    into->low_z = from.low_z;
    into->low_bgr = from.low_bgr;
  }
}

}  // namespace

FrameCells frameCells(const stereo::PointCloud& cloud, const Eigen::Isometry3d& base_T_optical,
                      const TopViewParams& p, DropCounts* counts) {
  validate(p);
  const geo::GridGeometry grid = topViewGrid(p);
  const size_t n_cells = static_cast<size_t>(grid.width) * grid.height;
  // Stripes of the cloud are summed in parallel and merged in stripe order, so the result
  // does not depend on the scheduling (only, in the last bits, on the thread count).
  const int stripes = static_cast<int>(std::clamp<size_t>(cloud.size() / 20000, 1, std::max(1, cv::getNumThreads())));
  std::vector<std::vector<CellSum>> sums(stripes);
  std::vector<DropCounts> dropped(stripes);
  cv::parallel_for_(cv::Range(0, stripes), [&](const cv::Range& range) {
    for (int s = range.start; s < range.end; ++s) {
      sums[s].assign(n_cells, CellSum());
      sumPoints(cloud, cloud.size() * s / stripes, cloud.size() * (s + 1) / stripes, base_T_optical, p, grid,
                &sums[s], &dropped[s]);
    }
  });
  for (int s = 1; s < stripes; ++s) {
    for (size_t c = 0; c < n_cells; ++c) merge(sums[s][c], &sums[0][c]);
    dropped[0].invalid += dropped[s].invalid;
    dropped[0].above_camera += dropped[s].above_camera;
    dropped[0].out_of_range += dropped[s].out_of_range;
    dropped[0].kept += dropped[s].kept;
  }
  FrameCells cells;
  for (const CellSum& c : sums[0]) {
    if (c.count < p.min_points) continue;
    const float n = static_cast<float>(c.count);
    cells.xyz.emplace_back(c.x / n, c.y / n, p.lowest_z ? c.low_z : c.z / n);
    cells.bgr.push_back(p.lowest_z ? c.low_bgr : cv::Vec3f(c.b / n, c.g / n, c.r / n));
  }
  if (counts) *counts = dropped[0];
  return cells;
}

TopView rasterize(const std::vector<const FrameCells*>& frames,
                  const std::vector<Eigen::Isometry3d>& current_T_frame,
                  const std::vector<double>& weights, const TopViewParams& p) {
  validate(p);
  if (frames.size() != current_T_frame.size() || frames.size() != weights.size()) {
    throw std::invalid_argument("top view rasterize: frames, poses and weights differ in number");
  }
  TopView view;
  view.grid = topViewGrid(p);
  const int w = view.grid.width, h = view.grid.height;
  cv::Mat sum(h, w, CV_32FC3, cv::Scalar::all(0)), weight(h, w, CV_32FC1, cv::Scalar(0));
  cv::Mat low(h, w, CV_32FC1, cv::Scalar(std::numeric_limits<float>::infinity()));
  auto* sum_px = sum.ptr<cv::Vec3f>();
  auto* weight_px = weight.ptr<float>();
  auto* low_px = low.ptr<float>();
  for (size_t f = 0; f < frames.size(); ++f) {
    const Eigen::Matrix3f R = current_T_frame[f].linear().cast<float>();
    const Eigen::Vector3f t = current_T_frame[f].translation().cast<float>();
    const float wf = static_cast<float>(weights[f]);
    const FrameCells& cells = *frames[f];
    for (size_t i = 0; i < cells.xyz.size(); ++i) {
      const Eigen::Vector3f b = R * cells.xyz[i] + t;
      const int cell = cellIndex(view.grid, b.x(), b.y());
      if (cell < 0) continue;
      if (p.lowest_z) {
        // The lowest observation wins outright: moving objects stand above the road.
        if (b.z() < low_px[cell]) {
          low_px[cell] = b.z();
          sum_px[cell] = cells.bgr[i];
          weight_px[cell] = 1.0f;
        }
      } else {
        sum_px[cell] += wf * cells.bgr[i];
        weight_px[cell] += wf;
      }
    }
  }
  view.known = weight > 0.0f;
  cv::Mat safe_weight;
  cv::max(weight, 1e-12f, safe_weight);
  cv::Mat weight3;
  cv::merge(std::vector<cv::Mat>{safe_weight, safe_weight, safe_weight}, weight3);
  cv::Mat mean = sum / weight3;
  mean.convertTo(view.bgr, CV_8UC3);
  view.bgr.setTo(cv::Scalar::all(0), view.known == 0);
  cv::cvtColor(view.bgr, view.grey, cv::COLOR_BGR2GRAY);
  return view;
}

void computeFeatures(TopView* view, const maps::FeatureParams& params) {
  // The known cells are both the region and the valid area: the operator then also keeps
  // clear of the view's borders, where the local background is unknown.
  view->features = maps::thresholdFeatures(view->grey, view->known, view->known,
                                           view->grid.resolution, params);
}

}  // namespace satloc::topview
