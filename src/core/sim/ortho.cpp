#include "satloc/sim/renderer.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core/utility.hpp>

#include "satloc/sim/noise.h"

namespace satloc::sim {

using Eigen::Vector3d;
using Eigen::Vector3f;

OrthoImages render_ortho(const Scene& scene, const std::vector<Primitive>& extra, double x0, double y0, int width,
                         int height, double resolution, int supersample) {
  OrthoImages out;
  out.rgb.create(height, width, CV_32FC3);
  out.road.create(height, width, CV_8U);
  out.label.create(height, width, CV_8U);
  // The extra objects are indexed by a scene of their own (no roads needed).
  const Scene extras(RoadNetwork({}), Terrain(), extra, 0);
  const int ss = std::max(1, supersample);
  const double fp = resolution / ss;
  const Vector3d down(0, 0, -1);
  const size_t spp = static_cast<size_t>(ss) * ss;
  cv::parallel_for_(cv::Range(0, height), [&](const cv::Range& range) {
    std::vector<int> near, near_extra;
    std::vector<Vector3f> colours(static_cast<size_t>(width) * spp);
    std::vector<uint8_t> labels(colours.size());
    // Ground samples of the row, their albedo evaluated in one batch (Scene::ground_batch).
    std::vector<double> gx, gy, gfp;
    std::vector<Vector3d> gn;
    std::vector<size_t> gslot;
    std::vector<SurfaceSample> galbedo;
    for (int r = range.start; r < range.end; ++r) {
      gx.clear(), gy.clear(), gfp.clear(), gn.clear(), gslot.clear();
      for (int c = 0; c < width; ++c)
        for (int j = 0; j < ss; ++j)
          for (int i = 0; i < ss; ++i) {
            const size_t slot = static_cast<size_t>(c) * spp + static_cast<size_t>(j * ss + i);
            const double x = x0 + (c + (i + 0.5) / ss) * resolution;
            const double y = y0 + (height - r - 1 + (j + 0.5) / ss) * resolution;
            const Vector3d o(x, y, scene.terrain().height(x, y) + 300.0);
            double best = 300.0 + 1e-6;
            const Primitive* obj = nullptr;
            Vector3d n(0, 0, 1);
            scene.statics_near(x, y, 0.0, &near);
            extras.statics_near(x, y, 0.0, &near_extra);
            auto test = [&](const Primitive& p) {
              double t;
              Vector3d nn;
              if (intersect(p, o, down, 1e-3, best, &t, &nn)) {
                best = t;
                obj = &p;
                n = nn;
              }
            };
            for (int k : near) test(scene.statics()[k]);
            for (int k : near_extra) test(extras.statics()[k]);
            if (obj) {
              colours[slot] = scene.shade(primitive_albedo(*obj, o + best * down, n, fp), n);
              labels[slot] = obj->label;
            } else {
              const Eigen::Vector2d g = scene.terrain().gradient(x, y);
              gx.push_back(x), gy.push_back(y), gfp.push_back(fp), gslot.push_back(slot);
              gn.push_back(Vector3d(-g.x(), -g.y(), 1.0).normalized());
            }
          }
      galbedo.resize(gx.size());
      scene.ground_batch(static_cast<int>(gx.size()), gx.data(), gy.data(), gfp.data(), galbedo.data());
      for (size_t k = 0; k < gx.size(); ++k) {
        colours[gslot[k]] = scene.shade(galbedo[k].albedo, gn[k]);
        labels[gslot[k]] = galbedo[k].label;
      }
      auto* rgb = out.rgb.ptr<float>(r);
      for (int c = 0; c < width; ++c) {
        Vector3f sum(0, 0, 0);
        for (size_t k = 0; k < spp; ++k) sum += colours[static_cast<size_t>(c) * spp + k];
        sum /= static_cast<float>(ss * ss);
        for (int ch = 0; ch < 3; ++ch) rgb[3 * c + ch] = sum[ch];
        out.label.at<uint8_t>(r, c) = labels[static_cast<size_t>(c) * spp + static_cast<size_t>((ss / 2) * ss + ss / 2)];
        const double xc = x0 + (c + 0.5) * resolution, yc = y0 + (height - r - 0.5) * resolution;
        out.road.at<uint8_t>(r, c) = scene.roads().on_road(xc, yc) ? 1 : 0;
      }
    }
  });
  return out;
}

}  // namespace satloc::sim
