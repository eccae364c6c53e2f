// Error-state Kalman filter of one foot (15 states), after Foxlin 2005 and the
// OpenShoe filter (Nilsson et al. 2012).
//
// Error state dx = [dp(3) dv(3) phi(3) dba(3) dbg(3)], nav frame ENU.
// Attitude error phi is in the navigation frame: C_true = exp([phi x]) C_est.
// Biases: true = estimate + error. Continuous error dynamics (derivation in
// docs/navigation.md, "Error-state filter"):
//   dp'  = dv
//   dv'  = -[f_n x] phi - C dba + w_a
//   phi' = -C dbg + w_g
//   dba' = w_ba,  dbg' = w_bg
// Discretised to first order: F = I + A dt, Qd = G Qc G' dt (isotropic noise
// so that C Qc C' = Qc).
//
// The covariance is updated in Joseph form and symmetrised after every step so
// that it stays symmetric positive definite in float over long walks; a test
// checks this over an hour of walking.
#pragma once

#include "common/eigen.h"
#include "common/nav/pose_clone.h"
#include "common/nav/strapdown.h"

namespace magstride {

template <typename T>
struct FilterNoise {
  // Process noise as densities. Deliberately far above the ADIS16470's own
  // figures (VRW 6e-4 m/s^2/sqrt(Hz), ARW 1e-4 rad/s/sqrt(Hz)): it has to
  // cover what the model lacks (scale, misalignment, vibration, the foot never
  // quite still at stance). These equal OpenShoe's and PyShoe's per-sample
  // 0.5 m/s^2 and 0.5 deg/s at 200-250 Hz. With the data sheet's own figures
  // the filter was overconfident on real recordings (OpenShoe loop closure
  // 5.6 % of distance against 0.4 % with these; docs/navigation.md).
  T accel_noise_mps2_rthz = T(0.03);
  T gyro_noise_radps_rthz = T(5.5e-4);
  T accel_bias_rw_mps3_rthz = T(1e-5);
  T gyro_bias_rw_radps2_rthz = T(1e-7);
  T zupt_sigma_mps = T(0.01);
  T zaru_sigma_radps = T(0.005);
  // Initial standard deviations (after alignment).
  T init_pos_sigma_m = T(1e-3);
  T init_vel_sigma_mps = T(1e-2);
  T init_tilt_sigma_rad = T(0.01);
  T init_yaw_sigma_rad = T(1e-3);  // heading defines the frame: nearly exact
  // Bias priors are tight on purpose: on a walking foot ZUPT barely separates
  // accelerometer bias from tilt, nor gyro bias from heading, and loose priors
  // let the bias states soak up model errors (measured: height and loop
  // closure several times worse, docs/navigation.md). The gyro bias is known
  // from the alignment's still period to about its noise over that time.
  T init_accel_bias_sigma_mps2 = T(1e-3);
  T init_gyro_bias_sigma_radps = T(3e-5);
};

template <typename T>
class ErrorStateFilter {
 public:
  static constexpr int kN = 15;
  using Cov = Eigen::Matrix<T, kN, kN>;
  using ErrVec = Eigen::Matrix<T, kN, 1>;
  enum Index : int { kPos = 0, kVel = 3, kAtt = 6, kAccBias = 9, kGyroBias = 12 };

  explicit ErrorStateFilter(const FilterNoise<T>& noise) : noise_(noise) { reset(); }

  void reset();

  // Covariance propagation over one interval.
  void predict(const Vec3<T>& f_n_mps2, const Quat<T>& q_nav_from_body, T dt_s);

  // Zero-velocity update: the foot is still, so the true velocity is zero.
  // Returns the innovation's normalised squared norm (for diagnostics).
  T update_zero_velocity(NavState<T>& state);

  // The same when the still foot turns about a ground contact (heel or
  // forefoot rocker): the sensor's true velocity is the rate times the lever,
  // `expected_vel_n_mps`. H is taken as the plain ZUPT's: the attitude and
  // gyro-bias terms of the exact Jacobian ([u x] phi and C [r x] dbg, with
  // u the expected velocity, at most a few cm/s while the foot is called
  // still) are second order against the velocity error itself.
  T update_velocity(NavState<T>& state, const Vec3<T>& expected_vel_n_mps);

  // A measurement of the height alone (the floor-level prior): the error
  // state's vertical position row, noise sigma_m. Returns the normalised
  // squared innovation.
  T update_height(NavState<T>& state, T height_m, T sigma_m);

  // Zero-angular-rate update: the still foot's true body rate is zero, so the
  // corrected gyro reading observes the gyro bias.
  T update_zero_rate(NavState<T>& state, const Vec3<T>& body_rate_radps);

  const Cov& covariance() const { return P_; }
  Cov& covariance() { return P_; }
  const FilterNoise<T>& noise() const { return noise_; }

  // A measurement of the position and attitude errors together (the magnet
  // fit's pose correction): innovation [dp; phi] with full 6x6 covariance R.
  // Gated: returns false and changes nothing when the normalised innovation
  // exceeds `gate` (chi-square, 6 dof). `nis` receives the value either way.
  bool update_pose(NavState<T>& state, const Eigen::Matrix<T, 6, 1>& innovation,
                   const Eigen::Matrix<T, 6, 6>& R, T gate, T* nis);

  // Adds the error estimate to the nominal state (the error is then zero).
  static void inject(NavState<T>& state, const ErrVec& dx);

  // The pose error now is cloned (PoseClone); every later predict and
  // update carries it until update_clone() or drop_clone(). A covariance
  // written from outside (restart, merge) must drop it.
  void clone_pose();
  void drop_clone() { clone_.active = false; }
  bool has_clone() const { return clone_.active; }
  // A measurement of the pose error at the clone's instant (innovation
  // against the pose estimate then, as it was; covariance R), gated: NIS
  // above gate, nothing changes. The clone is used up.
  bool update_clone(NavState<T>& state, const Eigen::Matrix<T, 6, 1>& innovation,
                    const Eigen::Matrix<T, 6, 6>& R, T gate, T* nis);
  // The clone's pose covariance (for a gate or a share's weight).
  const Eigen::Matrix<T, 6, 6>& clone_covariance() const { return clone_.Pcc; }

 private:
  // Measurement of one 3-vector block of the error state with isotropic noise.
  T update_block(NavState<T>& state, int block, const Vec3<T>& innovation, T sigma);
  // Gain applied to covariance and state: the Joseph form expanded for an H
  // that selects rows (Pb = H P, S = H P H' + R):
  //   (I - K H) P (I - K H)' + K R K' = P - K Pb - (K Pb)' + K S K',
  // exact for any gain, then symmetrised; the error is injected.
  template <int M>
  void apply_gain(NavState<T>& state, const Eigen::Matrix<T, kN, M>& K, const Eigen::Matrix<T, M, kN>& Pb,
                  const Eigen::Matrix<T, M, M>& S, const Eigen::Matrix<T, M, 1>& innovation);

  FilterNoise<T> noise_;
  Cov P_;
  PoseClone<T, kN> clone_;
};

extern template class ErrorStateFilter<float>;
extern template class ErrorStateFilter<double>;

}  // namespace magstride
