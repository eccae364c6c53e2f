#include "common/relpose/relpose_frame_merge.h"

#include <cmath>

namespace magstride {

template <typename T>
bool FrameMerge<T>::try_merge(FootNavigator<T>& left, const FootNavigator<T>& right, const FootOutput<T>& out_left,
                              const FootOutput<T>& out_right) {
  if (merged_ || !(out_left.aligned && out_right.aligned && out_left.in_stance && out_right.in_stance)) return false;
  merge(left, right);
  merged_ = true;
  return true;
}

template <typename T>
void FrameMerge<T>::merge(FootNavigator<T>& left, const FootNavigator<T>& right) const {
  NavState<T>& L = left.mutable_state();
  const NavState<T>& R = right.state();
  const Mat3<T> CR = R.q_nav_from_body.toRotationMatrix();
  const Mat3<T> CL = L.q_nav_from_body.toRotationMatrix();
  // Headings of the body x axes (square roots only: eigen.h).
  const T nR = std::sqrt(CR(0, 0) * CR(0, 0) + CR(1, 0) * CR(1, 0));
  const T nL = std::sqrt(CL(0, 0) * CL(0, 0) + CL(1, 0) * CL(1, 0));
  // Rotate the left frame so its heading equals the right's (parallel feet),
  // then place it at the donning offset.
  const Quat<T> dq = quat_from_rotvec(Vec3<T>(T(0), T(0), config_.initial_relative_yaw_rad)) *
                     yaw_quat_between<T>(CL(0, 0) / nL, CL(1, 0) / nL, CR(0, 0) / nR, CR(1, 0) / nR);
  const Quat<T> qyaw = yaw_quat_between<T>(T(1), T(0), CR(0, 0) / nR, CR(1, 0) / nR);
  L.q_nav_from_body = (dq * L.q_nav_from_body).normalized();
  L.vel_n_mps = dq * L.vel_n_mps;
  L.pos_n_m = R.pos_n_m + qyaw * config_.initial_offset_m;
  // The position and the heading start from the donning guess's sigmas,
  // uncorrelated with the rest.
  left.mutable_filter().drop_clone();
  auto& P = left.mutable_filter().covariance();
  using F = ErrorStateFilter<T>;
  const T sp = config_.initial_pos_sigma_m, sy = config_.initial_yaw_sigma_rad;
  P.template block<3, F::kN>(F::kPos, 0).setZero();
  P.template block<F::kN, 3>(0, F::kPos).setZero();
  for (int i = 0; i < 3; ++i) P(F::kPos + i, F::kPos + i) = sp * sp;
  P.row(F::kAtt + 2).setZero();
  P.col(F::kAtt + 2).setZero();
  P(F::kAtt + 2, F::kAtt + 2) = sy * sy;
}

template class FrameMerge<float>;
template class FrameMerge<double>;

}  // namespace magstride
