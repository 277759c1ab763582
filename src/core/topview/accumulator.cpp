#include <cmath>

#include "satloc/topview/top_view.h"

namespace satloc::topview {

TopViewAccumulator::TopViewAccumulator(const TopViewParams& params) : params_(params) {
  validate(params_);
}

void TopViewAccumulator::add(FrameCells cells, const Eigen::Isometry3d& odom_T_base) {
  frames_.push_back(Frame{std::move(cells), odom_T_base});
  while (frames_.size() > static_cast<size_t>(params_.frames)) frames_.pop_front();
}

TopView TopViewAccumulator::view() const {
  std::vector<const FrameCells*> cells;
  std::vector<Eigen::Isometry3d> current_T_frame;
  std::vector<double> weights;
  if (!frames_.empty()) {
    const Eigen::Isometry3d current_T_odom = frames_.back().odom_T_base.inverse();
    const size_t n = frames_.size();
    for (size_t i = 0; i < n; ++i) {
      cells.push_back(&frames_[i].cells);
      current_T_frame.push_back(current_T_odom * frames_[i].odom_T_base);
      weights.push_back(std::pow(params_.decay, static_cast<double>(n - 1 - i)));
    }
  }
  return rasterize(cells, current_T_frame, weights, params_);
}

}  // namespace satloc::topview
