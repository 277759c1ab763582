#include "satloc/sim/renderer.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core/utility.hpp>

#include "satloc/sim/noise.h"

namespace satloc::sim {

using Eigen::Vector3d;
using Eigen::Vector3f;

OrthoImages render_ortho(const Scene& scene, const std::vector<Primitive>& extra, double x0, double y0, int width,
                         int height, double resolution, int supersample, const Lighting* lighting) {
  OrthoImages out;
  out.rgb.create(height, width, CV_32FC3);
  out.road.create(height, width, CV_8U);
  out.label.create(height, width, CV_8U);
  // The extra objects are indexed by a scene of their own (no roads needed, no shadows:
  // theirs are cast below, on the scene's terrain).
  Lighting none;
  none.shadows = false;
  const Scene extras(RoadNetwork({}), Terrain(), extra, 0, none);
  // The light of this capture, and the casters of its sun (the scene's own when it is
  // the scene's sun).
  const Lighting& light = lighting ? *lighting : scene.lighting();
  const Vector3d sun = light.sun_direction();
  const bool own_sun = !lighting || (lighting->sun_azimuth_rad == scene.lighting().sun_azimuth_rad &&
                                     lighting->sun_elevation_rad == scene.lighting().sun_elevation_rad);
  ShadowCasters statics_casters, extra_casters;
  Shadows shadows;
  if (light.shadows) {
    if (!own_sun || !scene.shadow_casters()) statics_casters = ShadowCasters(scene.statics(), scene.terrain(), sun);
    extra_casters = ShadowCasters(extras.statics(), scene.terrain(), sun);
    shadows.statics = own_sun && scene.shadow_casters() ? scene.shadow_casters() : &statics_casters;
    shadows.dynamic = &extra_casters;
  }
  auto shade = [&](const Vector3f& albedo, const Vector3d& n, const Vector3d& x, const Primitive* self) {
    const float lit = n.dot(sun) > 0.0 ? shadows.lit(x, self) : 1.0f;
    return shade_surface(albedo, n, sun, light.ambient, lit);
  };
  const int ss = std::max(1, supersample);
  const double fp = resolution / ss;
  const Vector3d down(0, 0, -1);
  const size_t spp = static_cast<size_t>(ss) * ss;
  cv::parallel_for_(cv::Range(0, height), [&](const cv::Range& range) {
    std::vector<int> near, near_extra;
    std::vector<Vector3f> colours(static_cast<size_t>(width) * spp);
    std::vector<uint8_t> labels(colours.size());
    // Ground samples of the row, their albedo evaluated in one batch (Scene::ground_batch).
    std::vector<double> gx, gy, gz, gfp;
    std::vector<Vector3d> gn;
    std::vector<size_t> gslot;
    std::vector<SurfaceSample> galbedo;
    for (int r = range.start; r < range.end; ++r) {
      gx.clear(), gy.clear(), gz.clear(), gfp.clear(), gn.clear(), gslot.clear();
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
              const Vector3d hit = o + best * down;
              colours[slot] = shade(primitive_albedo(*obj, hit, n, fp), n, hit, obj);
              labels[slot] = obj->label;
            } else {
              const Eigen::Vector2d g = scene.terrain().gradient(x, y);
              gx.push_back(x), gy.push_back(y), gz.push_back(o.z() - 300.0), gfp.push_back(fp), gslot.push_back(slot);
              gn.push_back(Vector3d(-g.x(), -g.y(), 1.0).normalized());
            }
          }
      galbedo.resize(gx.size());
      scene.ground_batch(static_cast<int>(gx.size()), gx.data(), gy.data(), gfp.data(), galbedo.data());
      for (size_t k = 0; k < gx.size(); ++k) {
        colours[gslot[k]] = shade(galbedo[k].albedo, gn[k], Vector3d(gx[k], gy[k], gz[k]), nullptr);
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
