#include "satloc/odometry/matching.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <opencv2/video/tracking.hpp>

namespace satloc {
namespace odometry {
namespace {

struct Circle {
  int l0, r0, r1, l1;
  int distance;  // summed descriptor distance around the circle
};

int stereo_to_right(const FeatureSet& right, const Feature& f, const MatchParams& p) {
  const float tol = static_cast<float>(p.epipolar_tolerance_px);
  return right.best_match(f.descriptor, f.u - static_cast<float>(p.max_disparity_px), f.u, f.v - tol, f.v + tol,
                          p.max_descriptor_distance);
}

int stereo_to_left(const FeatureSet& left, const Feature& f, const MatchParams& p) {
  const float tol = static_cast<float>(p.epipolar_tolerance_px);
  return left.best_match(f.descriptor, f.u, f.u + static_cast<float>(p.max_disparity_px), f.v - tol, f.v + tol,
                         p.max_descriptor_distance);
}

int in_window(const FeatureSet& set, const Feature& f, const Eigen::Vector2d& centre, double radius,
              const MatchParams& p) {
  const float r = static_cast<float>(radius);
  const float u = static_cast<float>(centre.x());
  const float v = static_cast<float>(centre.y());
  return set.best_match(f.descriptor, u - r, u + r, v - r, v + r, p.max_descriptor_distance);
}

// Predicted positions at t of the point seen at (l0, r0) at t-1: (uL, vL, uR, vR), or false
// when the point cannot be predicted (no prediction, too far, or behind the camera).
bool predict_at_t(const Feature& l0, const Feature& r0, const StereoCamera& cam, const Eigen::Isometry3d* prediction,
                  const Eigen::Isometry3d& point_transform, Eigen::Vector4d& out) {
  if (prediction == nullptr) return false;
  // Integer features: a zero disparity is a distant point; half a pixel bounds its depth.
  const double d = std::max(0.5, static_cast<double>(l0.u - r0.u));
  const Eigen::Vector3d X = triangulate(cam, {l0.u, l0.v}, {l0.u - d, r0.v});
  const Eigen::Vector3d Xt = point_transform * X;
  if (Xt.z() < 0.5) return false;
  out = project(cam, Xt);
  return true;
}

std::vector<Circle> close_circles(const StereoFrame& prev, const StereoFrame& curr, const StereoCamera& cam,
                                  const MatchParams& p, const Eigen::Isometry3d* prediction) {
  const Eigen::Isometry3d point_transform = prediction ? prediction->inverse() : Eigen::Isometry3d::Identity();
  const auto& L0 = prev.left_features.features();
  const auto& R0 = prev.right_features.features();
  const auto& R1 = curr.right_features.features();
  const auto& L1 = curr.left_features.features();
  const double tol2 = p.circle_tolerance_px * p.circle_tolerance_px;
  std::vector<Circle> circles;
  for (std::size_t i = 0; i < L0.size(); ++i) {
    const Feature& fl0 = L0[i];
    const int r0 = stereo_to_right(prev.right_features, fl0, p);
    if (r0 < 0) continue;
    const Feature& fr0 = R0[static_cast<std::size_t>(r0)];
    Eigen::Vector4d pred;
    const bool predicted = predict_at_t(fl0, fr0, cam, prediction, point_transform, pred);
    const double radius = predicted ? p.predicted_search_radius_px : p.search_radius_px;
    const Eigen::Vector2d r1_centre = predicted ? Eigen::Vector2d(pred[2], pred[3]) : Eigen::Vector2d(fr0.u, fr0.v);
    const int r1 = in_window(curr.right_features, fr0, r1_centre, radius, p);
    if (r1 < 0) continue;
    const Feature& fr1 = R1[static_cast<std::size_t>(r1)];
    const int l1 = stereo_to_left(curr.left_features, fr1, p);
    if (l1 < 0) continue;
    const Feature& fl1 = L1[static_cast<std::size_t>(l1)];
    // Back to t-1 through the inverse of the predicted flow of this point.
    const Eigen::Vector2d l0_centre =
        predicted ? Eigen::Vector2d(fl1.u - (pred[0] - fl0.u), fl1.v - (pred[1] - fl0.v)) : Eigen::Vector2d(fl1.u, fl1.v);
    const int back = in_window(prev.left_features, fl1, l0_centre, radius, p);
    if (back < 0) continue;
    const Feature& fb = L0[static_cast<std::size_t>(back)];
    const double du = fb.u - fl0.u;
    const double dv = fb.v - fl0.v;
    if (du * du + dv * dv > tol2) continue;
    const int distance = descriptor_distance(fl0.descriptor, fr0.descriptor) +
                         descriptor_distance(fr0.descriptor, fr1.descriptor) +
                         descriptor_distance(fr1.descriptor, fl1.descriptor) +
                         descriptor_distance(fl1.descriptor, fl0.descriptor);
    circles.push_back({static_cast<int>(i), r0, r1, l1, distance});
  }
  return circles;
}

// Keeps the most similar circles of each bucket of left(t-1), so that the motion fit sees
// points spread over the whole image rather than crowded on one textured patch.
std::vector<Circle> bucket_circles(std::vector<Circle> circles, const StereoFrame& prev, const MatchParams& p) {
  const int size = std::max(1, p.match_bucket_size_px);
  const int cols = (prev.left.cols + size - 1) / size;
  const auto& L0 = prev.left_features.features();
  const auto bucket_of = [&](const Circle& c) {
    const Feature& f = L0[static_cast<std::size_t>(c.l0)];
    return static_cast<int>(f.v) / size * cols + static_cast<int>(f.u) / size;
  };
  std::stable_sort(circles.begin(), circles.end(), [&](const Circle& a, const Circle& b) {
    const int ba = bucket_of(a), bb = bucket_of(b);
    return ba != bb ? ba < bb : a.distance < b.distance;
  });
  std::vector<Circle> kept;
  int current = -1, count = 0;
  for (const Circle& c : circles) {
    const int b = bucket_of(c);
    if (b != current) { current = b; count = 0; }
    if (count++ < p.match_bucket_max) kept.push_back(c);
  }
  return kept;
}

// Sub-pixel positions by Lucas-Kanade from the left(t-1) patch into each other image,
// started at the matched corner; a large shift means the corners were not the same point.
void refine(const std::vector<cv::Mat>& reference, const std::vector<cv::Point2f>& ref_pts, const cv::Mat& target,
            std::vector<cv::Point2f>& pts, std::vector<unsigned char>& ok, const MatchParams& p) {
  if (ref_pts.empty()) return;
  std::vector<cv::Point2f> start = pts;
  std::vector<unsigned char> status;
  std::vector<float> err;
  const int w = std::max(5, p.refine_window_px | 1);
  cv::calcOpticalFlowPyrLK(reference, target, ref_pts, pts, status, err, cv::Size(w, w), 0,
                           cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 10, 0.01),
                           cv::OPTFLOW_USE_INITIAL_FLOW);
  const double max2 = p.refine_max_shift_px * p.refine_max_shift_px;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const cv::Point2f d = pts[i] - start[i];
    if (!status[i] || d.dot(d) > max2) ok[i] = 0;
  }
}

}  // namespace

CircularMatches circular_match(const StereoFrame& prev, const StereoFrame& curr, const StereoCamera& camera,
                               const MatchParams& params, const Eigen::Isometry3d* prediction) {
  CircularMatches out;
  std::vector<Circle> circles = close_circles(prev, curr, camera, params, prediction);
  out.circles_closed = static_cast<int>(circles.size());
  circles = bucket_circles(std::move(circles), prev, params);

  const auto& L0 = prev.left_features.features();
  const auto& R0 = prev.right_features.features();
  const auto& R1 = curr.right_features.features();
  const auto& L1 = curr.left_features.features();
  const std::size_t n = circles.size();
  std::vector<cv::Point2f> l0(n), r0(n), r1(n), l1(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Circle& c = circles[i];
    const Feature& a = L0[static_cast<std::size_t>(c.l0)];
    const Feature& b = R0[static_cast<std::size_t>(c.r0)];
    const Feature& d = R1[static_cast<std::size_t>(c.r1)];
    const Feature& e = L1[static_cast<std::size_t>(c.l1)];
    l0[i] = {a.u, a.v};
    r0[i] = {b.u, b.v};
    r1[i] = {d.u, d.v};
    l1[i] = {e.u, e.v};
  }
  std::vector<unsigned char> ok(n, 1);
  // The reference image's gradients are computed once for the three refinements.
  const int w = std::max(5, params.refine_window_px | 1);
  std::vector<cv::Mat> reference;
  cv::buildOpticalFlowPyramid(prev.left, reference, cv::Size(w, w), 0, true);
  refine(reference, l0, prev.right, r0, ok, params);
  refine(reference, l0, curr.right, r1, ok, params);
  refine(reference, l0, curr.left, l1, ok, params);

  out.matches.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (!ok[i]) continue;
    if (std::abs(l0[i].y - r0[i].y) > params.epipolar_tolerance_px ||
        std::abs(l1[i].y - r1[i].y) > params.epipolar_tolerance_px)
      continue;
    if (l0[i].x - r0[i].x < params.min_disparity_px || l1[i].x - r1[i].x < params.min_disparity_px) continue;
    StereoMatch m;
    m.left_prev = {l0[i].x, l0[i].y};
    m.right_prev = {r0[i].x, r0[i].y};
    m.right_curr = {r1[i].x, r1[i].y};
    m.left_curr = {l1[i].x, l1[i].y};
    out.matches.push_back(m);
  }
  return out;
}

double median_row_disparity(const FeatureSet& left, const FeatureSet& right, const MatchParams& p) {
  const auto& L = left.features();
  const std::size_t step = std::max<std::size_t>(1, L.size() / 200);
  const float h = static_cast<float>(p.row_check_window_px);
  std::vector<double> rows;
  for (std::size_t i = 0; i < L.size(); i += step) {
    const Feature& f = L[i];
    const int j = right.best_match(f.descriptor, f.u - static_cast<float>(p.max_disparity_px), f.u, f.v - h, f.v + h,
                                   p.max_descriptor_distance);
    if (j >= 0) rows.push_back(right.features()[static_cast<std::size_t>(j)].v - f.v);
  }
  if (rows.size() < 10) return -1.0;
  // The signed median: false matches in repetitive texture scatter both ways and cancel,
  // while a vertical misalignment shifts all true matches the same way.
  std::nth_element(rows.begin(), rows.begin() + static_cast<long>(rows.size() / 2), rows.end());
  return std::abs(rows[rows.size() / 2]);
}

}  // namespace odometry
}  // namespace satloc
