// How a fit's T_c / C_c moves a foot. The fit always moves the magnet's
// track: by G (C_c about the pivot p_0, then T_c). Step 3 corrects the
// magnet (left) foot by G, step 4 the magnetometer (right) foot by G^-1.
#pragma once

#include "common/eigen.h"
#include "common/nav/foot_navigator.h"
#include "common/relpose/relpose_fit.h"
#include "common/relpose/relpose_fit_job.h"

namespace magstride {

template <typename T>
struct CorrectionGeometry {
  using Vec6 = Eigen::Matrix<T, 6, 1>;
  using Mat6 = Eigen::Matrix<T, 6, 6>;

  // Step 4's segment: the corrected foot is the magnetometer foot, moved by G^-1.
  static bool moves_sensor_foot(SegmentKind kind) { return kind == SegmentKind::kSensorMoving; }
  // How a foot at lever (from the pivot p_0) moves when turned by A: under G
  // (A = C_c, then + T_c) or under G^-1 (- T_c, then A = C_c').
  static Vec3<T> foot_move(const Vec3<T>& lever, const Vec3<T>& T_c, const Mat3<T>& A, bool inverse);
  // The pose error of a foot at q implied by the fit (moved by G, or by G^-1
  // when inverse), and its Jacobian with respect to [T_c; rot].
  static void pose_measurement(const RelPoseFitResult<T>& r, const Vec3<T>& q, bool inverse, Vec6& z, Mat6& G);
  // The fit's correction as a move of the foot it corrects (the size gate).
  static Vec3<T> correction_move(SegmentKind kind, const RelPoseFitResult<T>& r, const FeetPositions<T>& feet);
  // The magnet's position on the left foot (the fit's pivot is a magnet
  // position; the lock's anchor is kept as one too).
  static Vec3<T> magnet_pos_m(const FootNavigator<T>& left, const Vec3<T>& magnet_pos_left_body_m) {
    return left.state().pos_n_m + left.state().q_nav_from_body * magnet_pos_left_body_m;
  }
};

extern template struct CorrectionGeometry<float>;
extern template struct CorrectionGeometry<double>;

}  // namespace magstride
