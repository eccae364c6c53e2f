// The shared frame: the magnet fit relates the two feet, so both must
// navigate in one frame. When both feet are first aligned and still, the
// left (magnet) foot's state is moved into the right foot's navigation frame
// assuming the donning pose: feet side by side and parallel (or
// initial_relative_yaw_rad apart), initial_offset_m apart in the right
// sensor's heading frame. The fits correct what that assumption got wrong
// (the sensors' mounting yaw, the real spacing).
#pragma once

#include "common/nav/foot_navigator.h"
#include "common/relpose/relpose_config.h"

namespace magstride {

template <typename T>
class FrameMerge {
 public:
  explicit FrameMerge(const RelPoseConfig<T>& config) : config_(config) {}

  // Merges once both feet are aligned and standing: true on that step.
  bool try_merge(FootNavigator<T>& left, const FootNavigator<T>& right, const FootOutput<T>& out_left,
                 const FootOutput<T>& out_right);
  bool merged() const { return merged_; }

 private:
  void merge(FootNavigator<T>& left, const FootNavigator<T>& right) const;

  const RelPoseConfig<T>& config_;
  bool merged_ = false;
};

extern template class FrameMerge<float>;
extern template class FrameMerge<double>;

}  // namespace magstride
