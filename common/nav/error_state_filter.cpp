#include "common/nav/error_state_filter.h"

namespace magstride {

template <typename T>
void ErrorStateFilter<T>::reset() {
  P_.setZero();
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
  const Mat3<T> C = q_nav_from_body.toRotationMatrix();
  Cov F = Cov::Identity();
  F.template block<3, 3>(kPos, kVel) = Mat3<T>::Identity() * dt_s;
  F.template block<3, 3>(kVel, kAtt) = -skew(f_n_mps2) * dt_s;
  F.template block<3, 3>(kVel, kAccBias) = -C * dt_s;
  F.template block<3, 3>(kAtt, kGyroBias) = -C * dt_s;

  // lazyProduct: coefficient-based products. Eigen's blocked GEMM path for
  // 15x15 keeps a heap fallback (malloc in the link), which the target forbids.
  const Cov FP = F.lazyProduct(P_);
  P_ = FP.lazyProduct(F.transpose());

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
  const ErrVec dx = K.lazyProduct(innovation);

  // Joseph form: P = (I - K H) P (I - K H)' + K R K'.
  Cov IKH = Cov::Identity();
  IKH.template block<kN, 3>(0, block) -= K;
  const Cov tmp = IKH.lazyProduct(P_);
  P_ = tmp.lazyProduct(IKH.transpose());
  P_ += r * K.lazyProduct(K.transpose());
  P_ = T(0.5) * (P_ + P_.transpose()).eval();

  inject(state, dx);
  return innovation.dot(S_inv * innovation);
}

template <typename T>
T ErrorStateFilter<T>::update_zero_velocity(NavState<T>& state) {
  return update_block(state, kVel, -state.vel_n_mps, noise_.zupt_sigma_mps);
}

template <typename T>
T ErrorStateFilter<T>::update_zero_rate(NavState<T>& state, const Vec3<T>& body_rate_radps) {
  // body_rate = w_meas - bg_est - earth; true rate 0 = body_rate - dbg.
  return update_block(state, kGyroBias, body_rate_radps, noise_.zaru_sigma_radps);
}

template class ErrorStateFilter<float>;
template class ErrorStateFilter<double>;

}  // namespace magstride
