// Error-state filter: consistency of the error model (NEES of the prediction
// over seeded Monte Carlo runs within chi-square bounds), conservative ZUPT,
// and a covariance that stays symmetric positive definite in float over an
// hour of walking.
#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "common/nav/foot_navigator.h"
#include "tools/sim/gait.h"
#include "tools/sim/random.h"

namespace magstride {
namespace {

using Eigen::Vector3d;
using Filter = ErrorStateFilter<double>;

// Error between truth and estimate in the filter's convention.
Filter::ErrVec error_state(const NavState<double>& truth, const NavState<double>& est) {
  Filter::ErrVec dx;
  dx.segment<3>(Filter::kPos) = truth.pos_n_m - est.pos_n_m;
  dx.segment<3>(Filter::kVel) = truth.vel_n_mps - est.vel_n_mps;
  const Eigen::AngleAxisd aa(truth.q_nav_from_body * est.q_nav_from_body.conjugate());
  dx.segment<3>(Filter::kAtt) = aa.angle() * aa.axis();
  dx.segment<3>(Filter::kAccBias) = truth.accel_bias_b_mps2 - est.accel_bias_b_mps2;
  dx.segment<3>(Filter::kGyroBias) = truth.gyro_bias_b_radps - est.gyro_bias_b_radps;
  return dx;
}

// Chi-square quantile by the Wilson-Hilferty approximation (accurate to
// <1 % for the hundreds of degrees of freedom used here).
double chi2_quantile(double dof, double z) {
  const double a = 2.0 / (9.0 * dof);
  return dof * std::pow(1.0 - a + z * std::sqrt(a), 3.0);
}

TEST(ErrorStateFilter, PredictionIsConsistentOverMonteCarlo) {
  FilterNoise<double> noise;
  noise.init_pos_sigma_m = 0.01;
  noise.init_vel_sigma_mps = 0.02;
  noise.init_tilt_sigma_rad = 0.01;
  noise.init_yaw_sigma_rad = 0.01;
  noise.init_accel_bias_sigma_mps2 = 0.02;
  noise.init_gyro_bias_sigma_radps = 0.002;
  const double g = 9.81, dt = 0.0025;
  const int steps = 800, runs = 60;
  sim::Rng rng(20261213);
  double nees_sum = 0.0;
  for (int run = 0; run < runs; ++run) {
    Filter filter(noise);
    const Filter::Cov P0 = filter.covariance();
    const Eigen::LLT<Filter::Cov> L0(P0);
    Filter::ErrVec z0;
    for (int i = 0; i < Filter::kN; ++i) z0(i) = rng.normal();
    const Filter::ErrVec dx0 = L0.matrixL() * z0;
    NavState<double> truth, est;
    truth.q_nav_from_body = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Vector3d(1, 2, 3).normalized()));
    est = truth;
    // Truth = estimate + error (the filter's convention).
    ErrorStateFilter<double>::inject(truth, dx0);
    Strapdown<double> sd_true(StrapdownConfig<double>{g, Vector3d::Zero()});
    Strapdown<double> sd_est(StrapdownConfig<double>{g, Vector3d::Zero()});
    ImuSample<double> prev_true, prev_meas;
    for (int k = 0; k <= steps; ++k) {
      const double t = k * dt;
      ImuSample<double> s;  // ideal body-frame signals of a lively motion
      s.time_us = int64_t(k) * 2500;
      s.gyro_b_radps = Vector3d(1.0 * std::sin(3 * t), 0.8 * std::cos(2 * t), 0.5);
      s.accel_b_mps2 = Vector3d(2 * std::sin(t), std::cos(3 * t), g + std::sin(2 * t));
      // The sensor reads truth + true bias + white noise (as the filter models).
      ImuSample<double> m = s;
      m.accel_b_mps2 += truth.accel_bias_b_mps2;
      m.gyro_b_radps += truth.gyro_bias_b_radps;
      for (int i = 0; i < 3; ++i) {
        m.accel_b_mps2(i) += rng.normal(noise.accel_noise_mps2_rthz / std::sqrt(dt));
        m.gyro_b_radps(i) += rng.normal(noise.gyro_noise_radps_rthz / std::sqrt(dt));
      }
      ImuSample<double> s_biased = s;  // truth integrates its own bias away
      s_biased.accel_b_mps2 += truth.accel_bias_b_mps2;
      s_biased.gyro_b_radps += truth.gyro_bias_b_radps;
      if (k > 0) {
        sd_true.propagate(truth, prev_true, s_biased, dt);
        const Vector3d f_n = sd_est.propagate(est, prev_meas, m, dt);
        filter.predict(f_n, est.q_nav_from_body, dt);
      }
      prev_true = s_biased;
      prev_meas = m;
    }
    const Filter::ErrVec dx = error_state(truth, est);
    nees_sum += dx.dot(filter.covariance().ldlt().solve(dx));
  }
  const double dof = double(Filter::kN) * runs;
  const double lo = chi2_quantile(dof, -1.96) / runs, hi = chi2_quantile(dof, 1.96) / runs;
  const double anees = nees_sum / runs;
  EXPECT_GT(anees, lo) << "filter too pessimistic";
  EXPECT_LT(anees, hi) << "filter overconfident: error model or noise wrong";
}

TEST(ErrorStateFilter, ZeroVelocityUpdateIsConservativeAtRest) {
  // The foot at rest: truth velocity is exactly 0, the ZUPT's sigma is larger
  // than that, so the velocity NEES after updates must not exceed the bound.
  FilterNoise<double> noise;
  sim::Rng rng(7);
  const double g = 9.81, dt = 0.0025;
  double nees_sum = 0;
  const int runs = 40;
  for (int run = 0; run < runs; ++run) {
    Filter filter(noise);
    NavState<double> est;
    est.vel_n_mps = Vector3d(rng.normal(0.01), rng.normal(0.01), rng.normal(0.01));
    Strapdown<double> sd(StrapdownConfig<double>{g, Vector3d::Zero()});
    ImuSample<double> prev;
    prev.accel_b_mps2 = Vector3d(0, 0, g);
    for (int k = 1; k <= 400; ++k) {
      ImuSample<double> m;
      m.time_us = k * 2500;
      m.accel_b_mps2 = Vector3d(0, 0, g) + Vector3d(rng.normal(0.04), rng.normal(0.04), rng.normal(0.04));
      m.gyro_b_radps = Vector3d(rng.normal(0.004), rng.normal(0.004), rng.normal(0.004));
      const Vector3d f_n = sd.propagate(est, prev, m, dt);
      filter.predict(f_n, est.q_nav_from_body, dt);
      filter.update_zero_velocity(est);
      prev = m;
    }
    const Eigen::Matrix3d Pv = filter.covariance().block<3, 3>(Filter::kVel, Filter::kVel);
    nees_sum += est.vel_n_mps.dot(Pv.ldlt().solve(est.vel_n_mps));
  }
  EXPECT_LT(nees_sum / runs, chi2_quantile(3.0 * runs, 1.96) / runs);
}

// An hour of simulated walking through the float navigator: the covariance
// must stay symmetric and positive definite all the way.
TEST(ErrorStateFilter, FloatCovarianceStaysSymmetricPositiveDefiniteForAnHour) {
  sim::Scenario sc;
  std::string err;
  ASSERT_TRUE(sim::parse_scenario_text("speed 1.3\nstand 3\nwalk 4700\nstand 2\n", "hour", sc, err)) << err;
  sim::GaitPlan plan(sc, sim::GaitParams(), 0.4, sim::Rng(99));
  ASSERT_GT(plan.duration_s(), 3600.0);
  FootNavConfig<float> cfg;
  cfg.strapdown.gravity_mps2 = 9.81f;
  cfg.detector.gravity_mps2 = 9.81f;
  FootNavigator<float> nav(cfg);
  sim::Rng rng(5);
  const double rate = 200.0, dt = 1.0 / rate;
  const Vector3d r_imu(0.12, 0, 0.07), ba(0.01, -0.02, 0.015), bg(0.002, -0.001, 0.0015);
  const size_t n = size_t(plan.duration_s() * rate);
  int checks = 0;
  double worst_asym = 0.0, min_eig = 1e300;
  for (size_t k = 0; k < n; ++k) {
    const double t = double(k) * dt;
    const sim::FootPose p = plan.pose(1, t, r_imu, Eigen::Matrix3d::Identity());
    const Eigen::Matrix3d Rt = p.R_world_from_body.transpose();
    ImuSample<float> s;
    s.time_us = int64_t(k) * 5000;
    const Vector3d f = Rt * (p.accel_mps2 + Vector3d(0, 0, 9.81)) + ba;
    const Vector3d w = p.omega_b_radps + bg;
    for (int i = 0; i < 3; ++i) {
      s.accel_b_mps2(i) = float(f(i) + rng.normal(0.01));
      s.gyro_b_radps(i) = float(w(i) + rng.normal(0.002));
    }
    nav.step(s);
    if (nav.aligned() && k % 4000 == 0) {
      const auto& P = nav.filter().covariance();
      ASSERT_TRUE(P.allFinite()) << "t=" << t;
      const double scale = double(P.cwiseAbs().maxCoeff());
      worst_asym = std::max(worst_asym, double((P - P.transpose()).cwiseAbs().maxCoeff()) / scale);
      // Eigenvalues of the correlation form (diagonal scaled to 1), in double:
      // scale-free, so huge position variances do not hide a bad bias block.
      const Eigen::Matrix<double, 15, 15> Pd = P.cast<double>();
      const Eigen::Matrix<double, 15, 1> d = Pd.diagonal().cwiseSqrt().cwiseInverse();
      const Eigen::Matrix<double, 15, 15> Corr = d.asDiagonal() * Pd * d.asDiagonal();
      const double e = Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 15, 15>>(Corr).eigenvalues().minCoeff();
      min_eig = std::min(min_eig, e);
      ASSERT_GT(e, 0.0) << "covariance lost positive definiteness at t=" << t << " s";
      ASSERT_TRUE((P.diagonal().array() > 0.0f).all()) << "t=" << t;
      ++checks;
    }
  }
  EXPECT_GT(checks, 150);
  EXPECT_LT(worst_asym, 1e-6);
  EXPECT_TRUE(nav.state().pos_n_m.allFinite());
  RecordProperty("min_correlation_eigenvalue", std::to_string(min_eig));
}

}  // namespace
}  // namespace magstride

namespace magstride {
namespace {

// The dense transition F = I + A the block-sparse prediction stands for.
Eigen::Matrix<double, 15, 15> dense_transition(const Eigen::Vector3d& f, const Eigen::Quaterniond& q, double dt) {
  Eigen::Matrix<double, 15, 15> F = Eigen::Matrix<double, 15, 15>::Identity();
  const Eigen::Matrix3d C = q.toRotationMatrix();
  F.block<3, 3>(0, 3) = Eigen::Matrix3d::Identity() * dt;
  F.block<3, 3>(3, 6) = -skew(Eigen::Vector3d(f)) * dt;
  F.block<3, 3>(3, 9) = -C * dt;
  F.block<3, 3>(6, 12) = -C * dt;
  return F;
}

// Q added to P's filter block starting at row/column `at`.
template <typename Mat>
void add_process_noise(const FilterNoise<double>& noise, double dt, int at, Mat& P) {
  for (int i = 0; i < 3; ++i) {
    P(at + 3 + i, at + 3 + i) += noise.accel_noise_mps2_rthz * noise.accel_noise_mps2_rthz * dt;
    P(at + 6 + i, at + 6 + i) += noise.gyro_noise_radps_rthz * noise.gyro_noise_radps_rthz * dt;
    P(at + 9 + i, at + 9 + i) += noise.accel_bias_rw_mps3_rthz * noise.accel_bias_rw_mps3_rthz * dt;
    P(at + 12 + i, at + 12 + i) += noise.gyro_bias_rw_radps2_rthz * noise.gyro_bias_rw_radps2_rthz * dt;
  }
}

// A dense, correlated covariance to start from.
Eigen::Matrix<double, 15, 15> correlated_covariance(uint64_t seed, double sigma) {
  sim::Rng rng(seed);
  Eigen::Matrix<double, 15, 15> L;
  for (int i = 0; i < 15; ++i)
    for (int j = 0; j < 15; ++j) L(i, j) = j <= i ? rng.normal(sigma) : 0.0;
  return L * L.transpose() + 1e-6 * Eigen::Matrix<double, 15, 15>::Identity();
}

// The height update (the floor-level prior) is the textbook Kalman update of
// one row: gain P h' / (h P h' + r), covariance (I - K h) P, the state moved
// by K times the innovation (position, velocity, attitude, biases alike).
TEST(ErrorStateFilter, HeightUpdateIsTheScalarKalmanUpdate) {
  FilterNoise<double> noise;
  ErrorStateFilter<double> filter(noise);
  filter.covariance() = correlated_covariance(17, 0.05);
  const Eigen::Matrix<double, 15, 15> P0 = filter.covariance();
  NavState<double> state;
  state.pos_n_m = Eigen::Vector3d(1.0, 2.0, 0.30);
  const double sigma = 0.01, floor_z = 0.25;
  const double nis = filter.update_height(state, floor_z, sigma);
  const Eigen::Matrix<double, 15, 1> h = Eigen::Matrix<double, 15, 1>::Unit(2);
  const double s = h.dot(P0 * h) + sigma * sigma;
  const Eigen::Matrix<double, 15, 1> K = P0 * h / s;
  const Eigen::Matrix<double, 15, 15> P = P0 - K * (h.transpose() * P0);
  EXPECT_LT((filter.covariance() - P).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_NEAR(nis, 0.05 * 0.05 / s, 1e-12);
  const Eigen::Matrix<double, 15, 1> dx = K * (floor_z - 0.30);
  EXPECT_NEAR(state.pos_n_m.z(), 0.30 + dx(2), 1e-14);
  EXPECT_NEAR(state.pos_n_m.x(), 1.0 + dx(0), 1e-14);
  EXPECT_NEAR(state.vel_n_mps.z(), dx(5), 1e-14);
  EXPECT_NEAR(state.accel_bias_b_mps2.z(), dx(11), 1e-14);
}

// The block-sparse prediction equals the dense F P F' + Q it replaces.
TEST(ErrorStateFilter, SparsePredictionEqualsDenseProduct) {
  FilterNoise<double> noise;
  ErrorStateFilter<double> filter(noise);
  filter.covariance() = correlated_covariance(11, 0.1);
  const Eigen::Matrix<double, 15, 15> P0 = filter.covariance();
  const Eigen::Vector3d f(1.2, -0.4, 9.9);
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -1, 0.2).normalized()));
  const double dt = 0.0025;
  filter.predict(f, q, dt);

  Eigen::Matrix<double, 15, 15> P = dense_transition(f, q, dt) * P0 * dense_transition(f, q, dt).transpose();
  add_process_noise(noise, dt, 0, P);
  EXPECT_LT((filter.covariance() - P).cwiseAbs().maxCoeff(), 1e-14);
}

// The pose clone (PoseClone) against the augmented filter it stands for,
// [c; x] with 21 states, done densely: clone, then predictions, ZUPTs, a
// pose update, a height update and a zero-rate update, then a measurement of the cloned
// pose. The covariance and the state after it agree to rounding.
TEST(ErrorStateFilter, PoseCloneEqualsTheAugmentedFilter) {
  using Mat21 = Eigen::Matrix<double, 21, 21>;
  using Vec21 = Eigen::Matrix<double, 21, 1>;
  FilterNoise<double> noise;
  ErrorStateFilter<double> filter(noise);
  sim::Rng rng(23);
  filter.covariance() = correlated_covariance(29, 0.05);
  NavState<double> state;
  state.vel_n_mps = Vector3d(0.3, -0.1, 0.05);
  NavState<double> ref = state;
  // The reference: c = the pose error [pos; att] now.
  const int pose[6] = {0, 1, 2, 6, 7, 8};
  Mat21 P = Mat21::Zero();
  P.block<15, 15>(6, 6) = filter.covariance();
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 15; ++j) P(i, 6 + j) = P(6 + j, i) = filter.covariance()(pose[i], j);
    for (int j = 0; j < 6; ++j) P(i, j) = filter.covariance()(pose[i], pose[j]);
  }
  Eigen::Matrix<double, 6, 1> c_est = Eigen::Matrix<double, 6, 1>::Zero();
  filter.clone_pose();
  ASSERT_TRUE(filter.has_clone());
  // One update of the reference: H rows over [c; x], innovation y; x is
  // injected into ref at once (as the filter does), c kept.
  auto ref_update = [&](const Eigen::MatrixXd& H, const Eigen::MatrixXd& R, const Eigen::VectorXd& y) {
    const Eigen::MatrixXd S = H * P * H.transpose() + R;
    const Eigen::MatrixXd K = P * H.transpose() * S.inverse();
    Vec21 e = Vec21::Zero();
    e.head<6>() = c_est;
    e += K * (y - H * e);
    c_est = e.head<6>();
    ErrorStateFilter<double>::inject(ref, e.tail<15>());
    P = (Mat21::Identity() - K * H) * P;
    P = 0.5 * (P + P.transpose()).eval();
  };
  const double dt = 0.0025;
  for (int k = 0; k < 40; ++k) {
    const Vector3d f(rng.normal(2.0), rng.normal(2.0), 9.81 + rng.normal(1.0));
    const Eigen::Quaterniond q(Eigen::AngleAxisd(0.02 * k, Vector3d(0.2, -0.3, 1).normalized()));
    filter.predict(f, q, dt);
    Mat21 F = Mat21::Identity();
    F.block<15, 15>(6, 6) = dense_transition(f, q, dt);
    P = F * P * F.transpose();
    add_process_noise(noise, dt, 6, P);
    Eigen::MatrixXd H = Eigen::MatrixXd::Zero(3, 21);
    if (k % 4 == 3) {  // a ZUPT: innovation -v
      H.block<3, 3>(0, 6 + 3).setIdentity();
      const Eigen::VectorXd y = -ref.vel_n_mps;
      filter.update_zero_velocity(state);
      ref_update(H, noise.zupt_sigma_mps * noise.zupt_sigma_mps * Eigen::Matrix3d::Identity(), y);
    } else if (k == 17) {  // a zero-rate update of the gyro bias
      H.block<3, 3>(0, 6 + 12).setIdentity();
      const Vector3d rate(1e-3, -2e-3, 5e-4);
      filter.update_zero_rate(state, rate);
      ref_update(H, noise.zaru_sigma_radps * noise.zaru_sigma_radps * Eigen::Matrix3d::Identity(), rate);
    } else if (k == 30) {  // a pose update of the filter's own pose
      Eigen::Matrix<double, 6, 1> z;
      z << 0.01, -0.02, 0.005, 0.002, -0.001, 0.004;
      const Eigen::Matrix<double, 6, 6> R = 1e-4 * Eigen::Matrix<double, 6, 6>::Identity();
      double nis = 0;
      ASSERT_TRUE(filter.update_pose(state, z, R, 1e30, &nis));
      Eigen::MatrixXd Hp = Eigen::MatrixXd::Zero(6, 21);
      for (int i = 0; i < 6; ++i) Hp(i, 6 + pose[i]) = 1.0;
      ref_update(Hp, R, z);
    } else if (k == 22) {  // a height update (the floor-level prior)
      Eigen::MatrixXd Hz = Eigen::MatrixXd::Zero(1, 21);
      Hz(0, 6 + 2) = 1.0;
      Eigen::VectorXd y(1);
      y(0) = 0.02 - ref.pos_n_m.z();
      filter.update_height(state, 0.02, 0.01);
      ref_update(Hz, 1e-4 * Eigen::MatrixXd::Identity(1, 1), y);
    }
  }
  // The measurement of the cloned pose.
  Eigen::Matrix<double, 6, 1> z;
  z << 0.03, 0.01, -0.02, 0.004, 0.003, -0.006;
  const Eigen::Matrix<double, 6, 6> R = 4e-4 * Eigen::Matrix<double, 6, 6>::Identity();
  double nis = 0;
  ASSERT_TRUE(filter.update_clone(state, z, R, 1e30, &nis));
  EXPECT_FALSE(filter.has_clone());
  Eigen::MatrixXd Hc = Eigen::MatrixXd::Zero(6, 21);
  Hc.block<6, 6>(0, 0).setIdentity();
  ref_update(Hc, R, z);
  EXPECT_LT((filter.covariance() - P.block<15, 15>(6, 6)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((state.pos_n_m - ref.pos_n_m).norm(), 1e-12);
  EXPECT_LT((state.vel_n_mps - ref.vel_n_mps).norm(), 1e-12);
  EXPECT_LT(state.q_nav_from_body.angularDistance(ref.q_nav_from_body), 1e-12);
  EXPECT_LT((state.accel_bias_b_mps2 - ref.accel_bias_b_mps2).norm(), 1e-12);
  EXPECT_LT((state.gyro_bias_b_radps - ref.gyro_bias_b_radps).norm(), 1e-12);
  // The clone moved the state: the test is not of a no-op.
  EXPECT_GT(state.pos_n_m.norm(), 1e-3);
}

}  // namespace
}  // namespace magstride

namespace magstride {
namespace {

// Alignment over a still window: its mean rate becomes the gyro bias; over a
// window in which the foot shuffles (rate spread above
// align_gyro_sd_max_radps) the bias starts at zero instead of at the motion's
// mean, which its tight prior would otherwise keep for the whole walk.
FootNavigator<double> align_on(double wobble_radps, const Vector3d& bias, uint64_t seed) {
  FootNavConfig<double> cfg;
  cfg.strapdown.gravity_mps2 = 9.81;
  cfg.detector.gravity_mps2 = 9.81;
  cfg.strapdown.earth_rate_n_radps.setZero();
  FootNavigator<double> nav(cfg);
  sim::Rng rng(seed);
  const double rate = 200.0;
  // A slow rocking about x (a shifting weight) of amplitude wobble_radps.
  for (int k = 0; k < int(1.5 * rate) && !nav.aligned(); ++k) {
    ImuSample<double> s;
    s.time_us = int64_t(k) * 5000;
    const double rock = wobble_radps * std::sin(2.0 * M_PI * 3.0 * k / rate);
    s.accel_b_mps2 = Vector3d(rng.normal(0.01), rng.normal(0.01), 9.81 + rng.normal(0.01));
    s.gyro_b_radps = bias + Vector3d(rock + rng.normal(0.002), rng.normal(0.002), rng.normal(0.002));
    nav.step(s, true);
  }
  return nav;
}

TEST(FootNavigator, AlignmentTakesTheGyroBiasOnlyFromATrulyStillWindow) {
  const Vector3d bias(0.003, -0.002, 0.0015);
  for (uint64_t seed : {1u, 2u, 3u}) {
    const FootNavigator<double> still = align_on(0.0, bias, seed);
    ASSERT_TRUE(still.aligned());
    EXPECT_TRUE(still.gyro_bias_from_alignment());
    EXPECT_LT((still.state().gyro_bias_b_radps - bias).norm(), 5e-4) << "seed " << seed;

    // Spread 0.05/sqrt(2) = 0.035 rad/s > 0.012: not a bias measurement.
    const FootNavigator<double> rocking = align_on(0.05, bias, seed);
    ASSERT_TRUE(rocking.aligned());
    EXPECT_FALSE(rocking.gyro_bias_from_alignment());
    EXPECT_EQ(rocking.state().gyro_bias_b_radps, Vector3d::Zero());
  }
}

}  // namespace
}  // namespace magstride

namespace magstride {
namespace {

// The rocker ZUPT: a foot the detector calls still while its heel rises about
// the forefoot (terminal stance). Exact IMU readings of a 0.1 rad heel rise
// over 1 s (peak rate 0.15 rad/s, well inside any still threshold) about a
// pivot 0.14 m ahead of and 0.07 m below the sensor: the sensor rises 13.6
// mm and moves 7.7 mm forward. With the lever the track follows it; the plain
// ZUPT holds the sensor where it was.
Vector3d heel_rise_end_position(const Vector3d& lever_b_m) {
  FootNavConfig<double> cfg;
  cfg.strapdown.gravity_mps2 = 9.81;
  cfg.detector.gravity_mps2 = 9.81;
  cfg.strapdown.earth_rate_n_radps.setZero();
  cfg.forefoot_lever_b_m = lever_b_m;
  FootNavigator<double> nav(cfg);
  const Vector3d pivot_to_imu_b(-0.14, 0.0, 0.07);
  const double rate = 400.0, t_still = 1.2, t_rise = 1.0, theta_max = 0.1;
  for (int k = 0; k < int((t_still + t_rise + 0.3) * rate); ++k) {
    const double t = k / rate;
    const double u = std::clamp((t - t_still) / t_rise, 0.0, 1.0);
    const bool rising = u > 0.0 && u < 1.0;
    const double th = theta_max * (3 * u * u - 2 * u * u * u);
    const double th1 = rising ? theta_max * (6 * u - 6 * u * u) / t_rise : 0.0;
    const double th2 = rising ? theta_max * (6 - 12 * u) / (t_rise * t_rise) : 0.0;
    const double c = std::cos(th), s = std::sin(th);
    Eigen::Matrix3d R, R1, R2;  // R_y(th) and its first two derivatives in th
    R << c, 0, s, 0, 1, 0, -s, 0, c;
    R1 << -s, 0, c, 0, 0, 0, -c, 0, -s;
    R2 << -c, 0, -s, 0, 0, 0, s, 0, -c;
    const Vector3d a_n = (th2 * R1 + th1 * th1 * R2) * pivot_to_imu_b;
    ImuSample<double> smp;
    smp.time_us = int64_t(k) * 2500;
    smp.accel_b_mps2 = R.transpose() * (a_n + Vector3d(0, 0, 9.81));
    smp.gyro_b_radps = Vector3d(0, th1, 0);
    nav.step(smp, true);
  }
  EXPECT_TRUE(nav.aligned());
  return nav.state().pos_n_m;
}

TEST(FootNavigator, RockerZuptFollowsAHeelRiseThatThePlainZuptLoses) {
  const double th = 0.1;
  const Vector3d truth = (Eigen::AngleAxisd(th, Vector3d::UnitY()).toRotationMatrix() - Eigen::Matrix3d::Identity()) *
                         Vector3d(-0.14, 0.0, 0.07);
  ASSERT_NEAR(truth.z(), 0.0136, 1e-4);
  const Vector3d rocker = heel_rise_end_position(Vector3d(0.14, 0.0, -0.07));
  const Vector3d plain = heel_rise_end_position(Vector3d::Zero());
  EXPECT_LT((rocker - truth).norm(), 1e-4) << rocker.transpose() << " vs " << truth.transpose();
  EXPECT_GT((plain - truth).norm(), 8e-3) << plain.transpose();
  // A lever with the wrong sign moves the track the wrong way: the test
  // would catch a flipped cross product.
  const Vector3d flipped = heel_rise_end_position(Vector3d(-0.14, 0.0, 0.07));
  EXPECT_GT((flipped - truth).norm(), 1.5e-2) << flipped.transpose();
}

}  // namespace
}  // namespace magstride
