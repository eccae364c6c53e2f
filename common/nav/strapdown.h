// Strapdown mechanisation of one foot in the local-level ENU frame.
//
// Sensors give rates and specific forces at sample instants, not increments, so
// the integrals over each interval are quadrature rules on samples:
//   third order (default, uniform spacing): the interval [k-1, k] of the
//     quadratic through samples k-2, k-1, k:  dt (5 x_k + 8 x_{k-1} - x_{k-2}) / 12,
//     applied to the body rate, to the specific force rotated into the
//     navigation frame, and to velocity;
//   second order (trapezoid) after a gap or a change of spacing of more than
//     10 %, where the quadratic would be wrong.
// A coning term (w0 x w1 dt^2 / 12) completes the attitude increment. Measured
// on 20 noise-free simulated 59 m walks at 400 Hz: the trapezoid alone left up
// to 9 mm horizontal error, the third-order rule up to 5 mm, of which 2-3 mm is
// the horizontal Earth rate that a heading-free INS cannot compensate
// (tests/unit/sim_consistency_test.cpp checks the 1 cm bound).
#pragma once

#include "common/eigen.h"
#include "common/nav/imu_sample.h"

namespace magstride {

template <typename T>
struct NavState {
  Vec3<T> pos_n_m = Vec3<T>::Zero();
  Vec3<T> vel_n_mps = Vec3<T>::Zero();
  Quat<T> q_nav_from_body = Quat<T>::Identity();
  Vec3<T> accel_bias_b_mps2 = Vec3<T>::Zero();
  Vec3<T> gyro_bias_b_radps = Vec3<T>::Zero();
};

template <typename T>
struct StrapdownConfig {
  T gravity_mps2 = T(9.80665);
  // Earth rotation in the navigation frame; zero disables the compensation.
  Vec3<T> earth_rate_n_radps = Vec3<T>::Zero();
};

template <typename T>
class Strapdown {
 public:
  explicit Strapdown(const StrapdownConfig<T>& config) : config_(config) {}

  // Advances `state` from sample `prev` to sample `cur` (dt from timestamps).
  // Returns the mean specific force in the navigation frame over the interval,
  // which the error-state filter needs for its transition matrix.
  Vec3<T> propagate(NavState<T>& state, const ImuSample<T>& prev,
                    const ImuSample<T>& cur, T dt_s);
  // Forgets the sample history (after alignment or a gap).
  void reset_history() { have_history_ = false; }

  // Body rate corrected for bias and Earth rotation at the given attitude.
  Vec3<T> body_rate(const NavState<T>& state, const Vec3<T>& gyro_b_radps) const;

  const StrapdownConfig<T>& config() const { return config_; }

 private:
  StrapdownConfig<T> config_;
  // Values at sample k-2 for the third-order rule.
  bool have_history_ = false;
  T dt_prev_s_ = T(0);
  Vec3<T> rate_prev_b_ = Vec3<T>::Zero();
  Vec3<T> force_prev_n_ = Vec3<T>::Zero();
  Vec3<T> vel_prev_n_ = Vec3<T>::Zero();
};

extern template class Strapdown<float>;
extern template class Strapdown<double>;

}  // namespace magstride
