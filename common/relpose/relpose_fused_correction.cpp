#include "common/relpose/relpose_fused_correction.h"

#include "common/relpose/relpose_correction_geometry.h"

namespace magstride {

namespace {

// The filter's 6x6 position and attitude block.
template <typename T>
Eigen::Matrix<T, 6, 6> pose_block(const typename ErrorStateFilter<T>::Cov& P) {
  using F = ErrorStateFilter<T>;
  Eigen::Matrix<T, 6, 6> B;
  const int idx[6] = {F::kPos, F::kPos + 1, F::kPos + 2, F::kAtt, F::kAtt + 1, F::kAtt + 2};
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) B(i, j) = P(idx[i], idx[j]);
  return B;
}

}  // namespace

template <typename T>
bool FusedCorrection<T>::apply(FootNavigator<T>& left, FootNavigator<T>& right, bool step4,
                               const RelPoseFitResult<T>& r, const FeetPositions<T>& feet, bool searched,
                               T search_reach_m, const Vec3<T>* clone_left_m) {
  using F = ErrorStateFilter<T>;
  using Geometry = CorrectionGeometry<T>;
  if (other_foot_ >= 0) land_other_share(left, right);
  FootNavigator<T>& moved = step4 ? right : left;
  FootNavigator<T>& other = step4 ? left : right;
  // The implied error of the moved foot's pose now, with the fit's
  // covariance mapped through its Jacobian.
  Vec6 z;
  Mat6 G;
  const bool cloned = clone_left_m && !step4 && !searched && moved.filter().has_clone();
  Geometry::pose_measurement(r, cloned ? *clone_left_m : step4 ? feet.right_m : feet.left_m, step4, z, G);
  const Mat6 Rm = G * r.covariance * G.transpose();
  if (searched) {
    // A searched fit is there because the foot's own position is known to a
    // stride at best: its position variance is opened to the search's reach
    // (half of it as sigma) so the gate judges the fit against that, not
    // against what the filter believed before it lost the magnet.
    auto& P = moved.mutable_filter().covariance();
    for (int i = 0; i < 3; ++i) P(F::kPos + i, F::kPos + i) += T(0.25) * search_reach_m * search_reach_m;
  }
  // The fit measures the difference of the two feet's errors. Both feet
  // share it by their own uncertainty (each filter sees the other's pose
  // covariance as measurement noise, so the gains are P_a (P_a + P_b + R)^-1
  // and the midpoint moves only as far as one foot is less certain than the
  // other); the cross-covariance this creates is not kept (two filters, not
  // one joint filter): docs/relpose-fit.md. Without the split the other foot
  // is taken as known and the moved foot follows it.
  const Mat6 P_moved = cloned ? moved.filter().clone_covariance() : pose_block<T>(moved.mutable_filter().covariance());
  const Mat6 P_other = pose_block<T>(other.mutable_filter().covariance());
  T nis = T(0);
  const Mat6 R_moved = config_.fused_both_feet ? Mat6(Rm + P_other) : Rm;
  const bool passed = cloned
      ? moved.mutable_filter().update_clone(moved.mutable_state(), z, R_moved, config_.gate_chi2, &nis)
      : moved.mutable_filter().update_pose(moved.mutable_state(), z, R_moved, config_.gate_chi2, &nis);
  if (!passed) return false;
  if (!config_.fused_both_feet) return true;
  // The other foot's share is applied at the next step: one 6-dof update per
  // cycle keeps the worst cycle where it was (docs/firmware.md). Already
  // gated, with the moved foot's update, as one measurement.
  other_fit_ = r;
  other_P_moved_ = P_moved;
  other_foot_ = step4 ? 0 : 1;
  return true;
}

template <typename T>
int FusedCorrection<T>::apply_other_share(FootNavigator<T>& left, FootNavigator<T>& right, NavState<T>& before) {
  const int foot = other_foot_;
  if (foot < 0) return -1;
  before = (foot == 0 ? left : right).state();
  land_other_share(left, right);
  return foot;
}

template <typename T>
void FusedCorrection<T>::land_other_share(FootNavigator<T>& left, FootNavigator<T>& right) {
  FootNavigator<T>& o = other_foot_ == 0 ? left : right;
  // The other foot moves by the inverse of the moved foot's correction
  // (step 3: the magnetometer foot by G^-1), about where it is now.
  Vec6 z;
  Mat6 Go;
  CorrectionGeometry<T>::pose_measurement(other_fit_, o.state().pos_n_m, other_foot_ == 1, z, Go);
  const Mat6 R = Go * other_fit_.covariance * Go.transpose() + other_P_moved_;
  T nis = T(0);
  o.mutable_filter().update_pose(o.mutable_state(), z, R, T(1e30), &nis);
  other_foot_ = -1;
}

template class FusedCorrection<float>;
template class FusedCorrection<double>;

}  // namespace magstride
