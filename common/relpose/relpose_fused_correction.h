// Fused mode: T_c / C_c with the fit's covariance is a measurement of the
// difference of the two feet's pose errors, gated by a chi-square test on
// the innovation; with fused_both_feet both feet take their share by their
// covariances (no joint filter: the cross-covariance is not kept).
#pragma once

#include "common/eigen.h"
#include "common/nav/foot_navigator.h"
#include "common/relpose/relpose_config.h"
#include "common/relpose/relpose_fit.h"
#include "common/relpose/relpose_fit_job.h"

namespace magstride {

template <typename T>
class FusedCorrection {
 public:
  explicit FusedCorrection(const RelPoseConfig<T>& config) : config_(config) {}

  // The corrected foot's update (moved: the magnetometer foot in step 4),
  // its position variance first opened by search_reach_m when searched.
  // False when the gate refused it. With fused_both_feet the other foot's
  // share is then due at the next step.
  // With clone_left_m (not null, step 3) the moved foot's update is of its
  // pose cloned at that position (ErrorStateFilter::update_clone).
  bool apply(FootNavigator<T>& left, FootNavigator<T>& right, bool step4, const RelPoseFitResult<T>& r,
             const FeetPositions<T>& feet, bool searched, T search_reach_m, const Vec3<T>* clone_left_m);
  // The other foot's share, if one is due: applied about where that foot is
  // now, and the foot returned (0 left, 1 right; before: its state until
  // now), else -1.
  int apply_other_share(FootNavigator<T>& left, FootNavigator<T>& right, NavState<T>& before);
  // A restart: the share due holds poses from before it.
  void cancel_other_share() { other_foot_ = -1; }

 private:
  using Vec6 = Eigen::Matrix<T, 6, 1>;
  using Mat6 = Eigen::Matrix<T, 6, 6>;

  const RelPoseConfig<T>& config_;
  // The share due, as the inverse of the moved foot's correction.
  void land_other_share(FootNavigator<T>& left, FootNavigator<T>& right);

  int other_foot_ = -1;  // the foot whose share is due (0 left, 1 right), -1 none
  RelPoseFitResult<T> other_fit_;
  Mat6 other_P_moved_ = Mat6::Zero();  // the moved foot's pose covariance before its update
};

extern template class FusedCorrection<float>;
extern template class FusedCorrection<double>;

}  // namespace magstride
