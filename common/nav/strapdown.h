// Strapdown mechanisation of one foot in the local-level ENU frame.
//
// Trapezoidal integration between consecutive samples: the attitude advances by
// the mean body rate (with a coning term), the specific force is rotated at both
// ends and averaged, velocity and position advance by the trapezoid rule. This is
// second order in the sample period, which is what lets noise-free simulated
// sensors reproduce the truth to millimetres over a 59 m walk.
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
                    const ImuSample<T>& cur, T dt_s) const;

  // Body rate corrected for bias and Earth rotation at the given attitude.
  Vec3<T> body_rate(const NavState<T>& state, const Vec3<T>& gyro_b_radps) const;

  const StrapdownConfig<T>& config() const { return config_; }

 private:
  StrapdownConfig<T> config_;
};

extern template class Strapdown<float>;
extern template class Strapdown<double>;

}  // namespace magstride
