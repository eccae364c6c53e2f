#include "common/nav/strapdown.h"

#include <cmath>

namespace magstride {

template <typename T>
Vec3<T> Strapdown<T>::body_rate(const NavState<T>& state,
                                const Vec3<T>& gyro_b_radps) const {
  const Vec3<T> earth_b = state.q_nav_from_body.conjugate() * config_.earth_rate_n_radps;
  return gyro_b_radps - state.gyro_bias_b_radps - earth_b;
}

template <typename T>
Vec3<T> Strapdown<T>::propagate(NavState<T>& state, const ImuSample<T>& prev,
                                const ImuSample<T>& cur, T dt_s) {
  const Vec3<T> w0 = body_rate(state, prev.gyro_b_radps);
  const Vec3<T> w1 = body_rate(state, cur.gyro_b_radps);
  const bool third_order =
      have_history_ && std::fabs(dt_s - dt_prev_s_) <= T(0.1) * dt_s;
  const T c = dt_s / T(12);
  const Vec3<T> coning = (w0.cross(w1)) * (dt_s * c);
  const Vec3<T> dtheta = third_order
      ? Vec3<T>(c * (T(5) * w1 + T(8) * w0 - rate_prev_b_) + coning)
      : Vec3<T>(T(0.5) * (w0 + w1) * dt_s + coning);

  const Quat<T> q0 = state.q_nav_from_body;
  Quat<T> q1 = q0 * quat_from_rotvec(dtheta);
  q1.normalize();

  const Vec3<T> f0_n = q0 * (prev.accel_b_mps2 - state.accel_bias_b_mps2);
  const Vec3<T> f1_n = q1 * (cur.accel_b_mps2 - state.accel_bias_b_mps2);
  const Vec3<T> f_n = T(0.5) * (f0_n + f1_n);
  const Vec3<T> gravity_n(T(0), T(0), config_.gravity_mps2);

  const Vec3<T> v0 = state.vel_n_mps;
  const Vec3<T> dv = third_order
      ? Vec3<T>(c * (T(5) * f1_n + T(8) * f0_n - force_prev_n_))
      : Vec3<T>(f_n * dt_s);
  const Vec3<T> v1 = v0 + dv - gravity_n * dt_s;
  state.pos_n_m += third_order ? Vec3<T>(c * (T(5) * v1 + T(8) * v0 - vel_prev_n_))
                               : Vec3<T>(T(0.5) * (v0 + v1) * dt_s);
  state.vel_n_mps = v1;
  state.q_nav_from_body = q1;

  have_history_ = true;
  dt_prev_s_ = dt_s;
  rate_prev_b_ = w0;
  force_prev_n_ = f0_n;
  vel_prev_n_ = v0;
  return f_n;
}

template class Strapdown<float>;
template class Strapdown<double>;

}  // namespace magstride
