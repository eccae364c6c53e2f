#include "common/relpose/relpose_patent_correction.h"

#include "common/relpose/relpose_correction_geometry.h"

namespace magstride {

template <typename T>
void PatentCorrection<T>::apply(FootNavigator<T>& moved, FootNavigator<T>& other, bool step4,
                                const RelPoseFitResult<T>& r, const Vec3<T>& q_moved_m) const {
  // Steps 3-4 as written reset the foot's rotation by all of C_c. Measured:
  // applying C_c's tilt made the walk diverge (the fit's tilt, a few degrees
  // uncertain, replaces a tilt that ZUPT and gravity know to a fraction of
  // a degree, and the next swing integrates gravity through the error). So
  // the position takes T_c and the rotation about the vertical, the
  // attitude only that heading part of C_c (docs/relpose-fit.md).
  NavState<T>& S = moved.mutable_state();
  const Vec3<T> yaw_only(T(0), T(0), step4 ? (config_.patent_step4_yaw ? -r.rot_c_rad.z() : T(0)) : r.rot_c_rad.z());
  const Quat<T> qz = quat_from_rotvec(yaw_only);
  const Mat3<T> Cz = qz.toRotationMatrix();
  const Vec3<T> lever = q_moved_m - r.pivot_n_m;
  S.pos_n_m += CorrectionGeometry<T>::foot_move(lever, r.T_c_m, Cz, step4);
  S.vel_n_mps = Cz * S.vel_n_mps;
  S.q_nav_from_body = (qz * S.q_nav_from_body).normalized();
  const bool share = config_.patent_share_heading || config_.mode == CorrectionMode::kChain;
  if (share && yaw_only.z() != T(0)) share_heading(moved, other, yaw_only.z());
}

template <typename T>
void PatentCorrection<T>::share_heading(FootNavigator<T>& moved, FootNavigator<T>& other, T yaw_rad) const {
  // The fit fixed the feet's relative heading; which foot's gyro was wrong
  // it cannot say. Both turn back together about the standing foot by the
  // standing foot's share (by the two heading variances), so the pair's
  // heading stays the average of both gyros' instead of following the
  // standing foot's alone; the relative pose just set is kept. Measured
  // (straight59, 20 seeds, with step 4): body 0.477 -> 0.294 m; the lone
  // standing foot's heading drift had become the pair's (docs/relpose-fit.md,
  // "Sharing the heading").
  using F = ErrorStateFilter<T>;
  const int k = F::kAtt + 2;
  NavState<T>& S = moved.mutable_state();
  auto& P_moved = moved.mutable_filter().covariance();
  const T var_m = P_moved(k, k);
  const T var_o = other.mutable_filter().covariance()(k, k);
  const T share_other = var_o / (var_m + var_o);
  const Quat<T> qb = quat_from_rotvec(Vec3<T>(T(0), T(0), -share_other * yaw_rad));
  const Mat3<T> Cb = qb.toRotationMatrix();
  NavState<T>& O = other.mutable_state();
  S.pos_n_m = O.pos_n_m + Cb * (S.pos_n_m - O.pos_n_m);
  S.vel_n_mps = Cb * S.vel_n_mps;
  S.q_nav_from_body = (qb * S.q_nav_from_body).normalized();
  O.vel_n_mps = Cb * O.vel_n_mps;
  O.q_nav_from_body = (qb * O.q_nav_from_body).normalized();
  // Reset, the moved foot's heading is now as uncertain as the other's: the
  // first fit takes the donning guess (initial_yaw_sigma_rad) on the moved
  // foot alone, later ones are split by how far each filter's yaw variance
  // grew since (the foot that just swung takes more; a constant-rate split
  // measured worse, docs/relpose-fit.md). The fit's own yaw variance is left
  // out: with it (its covariance says ~14 mrad, from the 8 % model-error
  // allowance) the moved foot kept a share near 1 and the pair followed the
  // standing foot again (body 0.557 m on 10 seeds, against 0.315 without).
  if (var_o < var_m) {
    P_moved.row(k).setZero();
    P_moved.col(k).setZero();
    P_moved(k, k) = var_o;
  }
}

template class PatentCorrection<float>;
template class PatentCorrection<double>;

}  // namespace magstride
