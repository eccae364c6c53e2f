#include "common/nav/error_state_filter.h"

namespace magstride {

template <typename T>
void ErrorStateFilter<T>::reset() {
  P_.setZero();
  clone_.active = false;
  const auto sq = [](T x) { return x * x; };
  for (int i = 0; i < 3; ++i) {
    P_(kPos + i, kPos + i) = sq(noise_.init_pos_sigma_m);
    P_(kVel + i, kVel + i) = sq(noise_.init_vel_sigma_mps);
    P_(kAtt + i, kAtt + i) = sq(i < 2 ? noise_.init_tilt_sigma_rad : noise_.init_yaw_sigma_rad);
    P_(kAccBias + i, kAccBias + i) = sq(noise_.init_accel_bias_sigma_mps2);
    P_(kGyroBias + i, kGyroBias + i) = sq(noise_.init_gyro_bias_sigma_radps);
  }
}

template <typename T>
void ErrorStateFilter<T>::predict(const Vec3<T>& f_n_mps2, const Quat<T>& q_nav_from_body,
                                  T dt_s) {
  // F = I + A with four non-zero 3x3 blocks of A:
  //   A[p,v] = I dt, A[v,phi] = -[f x] dt, A[v,ba] = -C dt, A[phi,bg] = -C dt.
  // P' = F P F' = P + M + M' + M A' with M = A P, whose only non-zero rows are
  // p, v and phi. Done by blocks this is ~6x fewer multiply-adds than the dense
  // 15x15 product (the dense form is kept in the tests as the reference).
  const Mat3<T> Cdt = q_nav_from_body.toRotationMatrix() * dt_s;
  const Mat3<T> Fdt = skew(f_n_mps2) * dt_s;
  Eigen::Matrix<T, 9, kN> M;
  M.template block<3, kN>(0, 0) = dt_s * P_.template block<3, kN>(kVel, 0);
  M.template block<3, kN>(3, 0) = -Fdt.lazyProduct(P_.template block<3, kN>(kAtt, 0)) -
                                  Cdt.lazyProduct(P_.template block<3, kN>(kAccBias, 0));
  M.template block<3, kN>(6, 0) = -Cdt.lazyProduct(P_.template block<3, kN>(kGyroBias, 0));
  // M A' (9x9): columns p, v, phi.
  Eigen::Matrix<T, 9, 9> MAt;
  MAt.template block<9, 3>(0, 0) = dt_s * M.template block<9, 3>(0, kVel);
  MAt.template block<9, 3>(0, 3) = -M.template block<9, 3>(0, kAtt).lazyProduct(Fdt.transpose()) -
                                   M.template block<9, 3>(0, kAccBias).lazyProduct(Cdt.transpose());
  MAt.template block<9, 3>(0, 6) = -M.template block<9, 3>(0, kGyroBias).lazyProduct(Cdt.transpose());

  if (clone_.active) {
    // Pcx F' = Pcx + Pcx A', A's blocks as above.
    const Eigen::Matrix<T, 6, kN>& C = clone_.Pcx;
    Eigen::Matrix<T, 6, 9> CAt;
    CAt.template leftCols<3>() = dt_s * C.template middleCols<3>(kVel);
    CAt.template middleCols<3>(3) = -C.template middleCols<3>(kAtt).lazyProduct(Fdt.transpose()) -
                                    C.template middleCols<3>(kAccBias).lazyProduct(Cdt.transpose());
    CAt.template rightCols<3>() = -C.template middleCols<3>(kGyroBias).lazyProduct(Cdt.transpose());
    clone_.Pcx.template leftCols<9>() += CAt;
  }
  P_.template block<9, kN>(0, 0) += M;
  P_.template block<kN, 9>(0, 0) += M.transpose();
  P_.template block<9, 9>(0, 0) += MAt;

  const auto sq = [](T x) { return x * x; };
  const T qv = sq(noise_.accel_noise_mps2_rthz) * dt_s;
  const T qa = sq(noise_.gyro_noise_radps_rthz) * dt_s;
  const T qba = sq(noise_.accel_bias_rw_mps3_rthz) * dt_s;
  const T qbg = sq(noise_.gyro_bias_rw_radps2_rthz) * dt_s;
  for (int i = 0; i < 3; ++i) {
    P_(kVel + i, kVel + i) += qv;
    P_(kAtt + i, kAtt + i) += qa;
    P_(kAccBias + i, kAccBias + i) += qba;
    P_(kGyroBias + i, kGyroBias + i) += qbg;
  }
  P_ = T(0.5) * (P_ + P_.transpose()).eval();
}

template <typename T>
void ErrorStateFilter<T>::inject(NavState<T>& state, const ErrVec& dx) {
  state.pos_n_m += dx.template segment<3>(kPos);
  state.vel_n_mps += dx.template segment<3>(kVel);
  const Vec3<T> phi = dx.template segment<3>(kAtt);
  state.q_nav_from_body = (quat_from_rotvec(phi) * state.q_nav_from_body).normalized();
  state.accel_bias_b_mps2 += dx.template segment<3>(kAccBias);
  state.gyro_bias_b_radps += dx.template segment<3>(kGyroBias);
}

template <typename T>
template <int M>
void ErrorStateFilter<T>::apply_gain(NavState<T>& state, const Eigen::Matrix<T, kN, M>& K,
                                     const Eigen::Matrix<T, M, kN>& Pb, const Eigen::Matrix<T, M, M>& S,
                                     const Eigen::Matrix<T, M, 1>& innovation) {
  const ErrVec dx = K.lazyProduct(innovation);
  const Cov KPb = K.lazyProduct(Pb);
  const Eigen::Matrix<T, kN, M> KS = K.lazyProduct(S);
  P_ -= KPb + KPb.transpose();
  P_ += KS.lazyProduct(K.transpose());
  P_ = T(0.5) * (P_ + P_.transpose()).eval();
  inject(state, dx);
}

template <typename T>
T ErrorStateFilter<T>::update_block(NavState<T>& state, int block, const Vec3<T>& innovation,
                                    T sigma) {
  // H selects three states, so H P H' and P H' are plain blocks of P.
  const T r = sigma * sigma;
  Mat3<T> S = P_.template block<3, 3>(block, block);
  S.diagonal().array() += r;
  // Closed-form 3x3 inverse: S is SPD and well conditioned (R is added), and
  // Eigen's LDLT solve with a 15-column right side pulls in a blocked
  // triangular product with a heap fallback.
  const Mat3<T> S_inv = S.inverse();
  const Eigen::Matrix<T, kN, 3> PHt = P_.template block<kN, 3>(0, block);
  const Eigen::Matrix<T, kN, 3> K = PHt.lazyProduct(S_inv);
  // At 15x15x3 multiply-adds instead of the 2 x 15^3 of the product form; the
  // hour-long float test guards positive definiteness.
  const Eigen::Matrix<T, 3, kN> Pb = PHt.transpose();
  if (clone_.active) {
    const Eigen::Matrix<T, 6, 3> CHt = clone_.Pcx.template middleCols<3>(block);
    clone_.template update<3>(CHt.lazyProduct(S_inv), CHt, Pb, innovation);
  }
  apply_gain<3>(state, K, Pb, S, innovation);
  return innovation.dot(S_inv * innovation);
}

template <typename T>
bool ErrorStateFilter<T>::update_pose(NavState<T>& state, const Eigen::Matrix<T, 6, 1>& innovation,
                                      const Eigen::Matrix<T, 6, 6>& R, T gate, T* nis) {
  using Mat6 = Eigen::Matrix<T, 6, 6>;
  using Vec6 = Eigen::Matrix<T, 6, 1>;
  // H selects rows kPos..kPos+2 and kAtt..kAtt+2.
  Eigen::Matrix<T, 6, kN> Pb;
  Pb.template topRows<3>() = P_.template middleRows<3>(kPos);
  Pb.template bottomRows<3>() = P_.template middleRows<3>(kAtt);
  Mat6 S;
  S.template leftCols<3>() = Pb.template middleCols<3>(kPos);
  S.template rightCols<3>() = Pb.template middleCols<3>(kAtt);
  S += R;
  const Eigen::LLT<Mat6> llt(S);
  if (llt.info() != Eigen::Success) return false;
  const Vec6 Sinv_y = llt.solve(innovation);
  const T d2 = innovation.dot(Sinv_y);
  if (nis) *nis = d2;
  if (!(d2 <= gate)) return false;
  // K = P H' S^-1, column by column (a matrix right side would take Eigen's
  // blocked solve and its heap fallback).
  Eigen::Matrix<T, kN, 6> K;
  for (int i = 0; i < kN; ++i) K.row(i) = llt.solve(Vec6(Pb.col(i))).transpose();
  if (clone_.active) {
    Mat6 CHt;
    CHt.template leftCols<3>() = clone_.Pcx.template middleCols<3>(kPos);
    CHt.template rightCols<3>() = clone_.Pcx.template middleCols<3>(kAtt);
    Mat6 L;
    for (int i = 0; i < 6; ++i) L.row(i) = llt.solve(Vec6(CHt.row(i).transpose())).transpose();
    clone_.template update<6>(L, CHt, Pb, innovation);
  }
  apply_gain<6>(state, K, Pb, S, innovation);
  return true;
}

template <typename T>
void ErrorStateFilter<T>::clone_pose() {
  Eigen::Matrix<T, 6, kN> rows;
  rows.template topRows<3>() = P_.template middleRows<3>(kPos);
  rows.template bottomRows<3>() = P_.template middleRows<3>(kAtt);
  clone_.take(rows, kPos, kAtt);
}

template <typename T>
bool ErrorStateFilter<T>::update_clone(NavState<T>& state, const Eigen::Matrix<T, 6, 1>& innovation,
                                       const Eigen::Matrix<T, 6, 6>& R, T gate, T* nis) {
  using Mat6 = Eigen::Matrix<T, 6, 6>;
  using Vec6 = Eigen::Matrix<T, 6, 1>;
  if (!clone_.active) return false;
  // The measurement is of c: H_aug = [I 0], S = Pcc + R, K = Pxc S^-1, and
  // the innovation is what the updates since the clone have not already
  // taken (shift).
  const Vec6 y = innovation - clone_.shift;
  const Mat6 S = clone_.Pcc + R;
  const Eigen::LLT<Mat6> llt(S);
  if (llt.info() != Eigen::Success) return false;
  const T d2 = y.dot(llt.solve(y));
  if (nis) *nis = d2;
  if (!(d2 <= gate)) return false;
  Eigen::Matrix<T, kN, 6> K;
  for (int i = 0; i < kN; ++i) K.row(i) = llt.solve(Vec6(clone_.Pcx.col(i))).transpose();
  P_ -= K.lazyProduct(clone_.Pcx);
  P_ = T(0.5) * (P_ + P_.transpose()).eval();
  inject(state, K.lazyProduct(y));
  clone_.active = false;
  return true;
}

template <typename T>
T ErrorStateFilter<T>::update_zero_velocity(NavState<T>& state) {
  return update_block(state, kVel, -state.vel_n_mps, noise_.zupt_sigma_mps);
}

template <typename T>
T ErrorStateFilter<T>::update_velocity(NavState<T>& state, const Vec3<T>& expected_vel_n_mps) {
  return update_block(state, kVel, expected_vel_n_mps - state.vel_n_mps, noise_.zupt_sigma_mps);
}

template <typename T>
T ErrorStateFilter<T>::update_height(NavState<T>& state, T height_m, T sigma_m) {
  // H selects one state: H P H' is a diagonal entry, P H' a column, and with
  // the optimal gain K = P h' / s the Joseph form is P - P h' h P / s. Done
  // in plain loops: through apply_gain's templates this rare update made the
  // per-sample ZUPT path cost 2,600 instructions more on the M7 (tools/budgets).
  constexpr int kZ = kPos + 2;
  const T s = P_(kZ, kZ) + sigma_m * sigma_m;
  const T y = height_m - state.pos_n_m.z();
  const T s_inv = T(1) / s;
  const ErrVec PHt = P_.col(kZ);
  if (clone_.active) {
    const Eigen::Matrix<T, 6, 1> CHt = clone_.Pcx.col(kZ);
    for (int i = 0; i < 6; ++i) {
      clone_.shift(i) += CHt(i) * s_inv * y;
      for (int j = i; j < 6; ++j) clone_.Pcc(j, i) = clone_.Pcc(i, j) -= CHt(i) * s_inv * CHt(j);
      for (int j = 0; j < kN; ++j) clone_.Pcx(i, j) -= CHt(i) * s_inv * PHt(j);
    }
  }
  // The upper triangle, mirrored: symmetric to the bit.
  for (int i = 0; i < kN; ++i)
    for (int j = i; j < kN; ++j) P_(j, i) = P_(i, j) -= PHt(i) * s_inv * PHt(j);
  ErrVec dx;
  for (int i = 0; i < kN; ++i) dx(i) = PHt(i) * s_inv * y;
  inject(state, dx);
  return y * y * s_inv;
}

template <typename T>
T ErrorStateFilter<T>::update_zero_rate(NavState<T>& state, const Vec3<T>& body_rate_radps) {
  // body_rate = w_meas - bg_est - earth; true rate 0 = body_rate - dbg.
  return update_block(state, kGyroBias, body_rate_radps, noise_.zaru_sigma_radps);
}

template class ErrorStateFilter<float>;
template class ErrorStateFilter<double>;

}  // namespace magstride
