#include "common/relpose/relpose_correction_geometry.h"

namespace magstride {

template <typename T>
Vec3<T> CorrectionGeometry<T>::foot_move(const Vec3<T>& lever, const Vec3<T>& T_c, const Mat3<T>& A, bool inverse) {
  // G: A = C_c about p_0, then T_c; G^-1: T_c undone first, then A = C_c'.
  if (inverse) return A * (lever - T_c) - lever;
  return A * lever + T_c - lever;
}

template <typename T>
void CorrectionGeometry<T>::pose_measurement(const RelPoseFitResult<T>& r, const Vec3<T>& q, bool inverse, Vec6& z,
                                             Mat6& G) {
  // G moves the magnet's track: C_c about p_0, then T_c. A foot at q moved by
  // G changes its pose error by z = [C_c (q - p_0) + T_c - (q - p_0); rot],
  // dz = [dT - [(q - p_0) x] dth; dth]. The same relative pose is the other
  // foot moved by G^-1: z = [C_c' (q - p_0 - T_c) - (q - p_0); -rot], with the
  // fit's left increments (C_c' <- C_c' exp(-[dth x])):
  // dz = [-C_c' dT + C_c' [(q - p_0 - T_c) x] dth; -dth].
  const Mat3<T> C = quat_from_rotvec(r.rot_c_rad).toRotationMatrix();
  const Vec3<T> lever = q - r.pivot_n_m;
  G.setZero();
  if (!inverse) {
    z.template head<3>() = foot_move(lever, r.T_c_m, C, false);
    z.template tail<3>() = r.rot_c_rad;
    G.setIdentity();
    G.template block<3, 3>(0, 3) = -skew(lever);
    return;
  }
  const Vec3<T> v = lever - r.T_c_m;
  z.template head<3>() = foot_move(lever, r.T_c_m, C.transpose(), true);
  z.template tail<3>() = -r.rot_c_rad;
  G.template block<3, 3>(0, 0) = -C.transpose();
  G.template block<3, 3>(0, 3) = C.transpose() * skew(v);
  G.template block<3, 3>(3, 3) = -Mat3<T>::Identity();
}

template <typename T>
Vec3<T> CorrectionGeometry<T>::correction_move(SegmentKind kind, const RelPoseFitResult<T>& r,
                                               const FeetPositions<T>& feet) {
  const Mat3<T> C = quat_from_rotvec(r.rot_c_rad).toRotationMatrix();
  const bool step4 = moves_sensor_foot(kind);
  const Vec3<T> lever = (step4 ? feet.right_m : feet.left_m) - r.pivot_n_m;
  return foot_move(lever, r.T_c_m, step4 ? Mat3<T>(C.transpose()) : C, step4);
}

template struct CorrectionGeometry<float>;
template struct CorrectionGeometry<double>;

}  // namespace magstride
