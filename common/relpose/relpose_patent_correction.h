// Patent and chain mode: the corrected foot is reset by the fit's T_c and by
// the heading part of C_c, as the document writes steps 3 and 4.
#pragma once

#include "common/eigen.h"
#include "common/nav/foot_navigator.h"
#include "common/relpose/relpose_config.h"
#include "common/relpose/relpose_fit.h"

namespace magstride {

template <typename T>
class PatentCorrection {
 public:
  explicit PatentCorrection(const RelPoseConfig<T>& config) : config_(config) {}

  // moved: the foot the fit corrects (the magnetometer foot in step 4, then
  // moved by G^-1), standing at q_moved_m at the segment's end; other: the
  // standing foot. Always lands.
  void apply(FootNavigator<T>& moved, FootNavigator<T>& other, bool step4, const RelPoseFitResult<T>& r,
             const Vec3<T>& q_moved_m) const;

 private:
  // Both feet turn back together about the other foot by its share of yaw_rad.
  void share_heading(FootNavigator<T>& moved, FootNavigator<T>& other, T yaw_rad) const;

  const RelPoseConfig<T>& config_;
};

extern template class PatentCorrection<float>;
extern template class PatentCorrection<double>;

}  // namespace magstride
