// Mechanisation on static and known analytic motions.
#include <cmath>

#include <gtest/gtest.h>

#include "common/nav/strapdown.h"

namespace magstride {
namespace {

template <typename T>
struct Integrator {
  Strapdown<T> sd;
  NavState<T> s;
  ImuSample<T> prev;
  explicit Integrator(T g) : sd(StrapdownConfig<T>{g, Vec3<T>::Zero()}) {}
  void step(const Vec3<T>& f_b, const Vec3<T>& w_b, int64_t t_us, T dt) {
    ImuSample<T> cur;
    cur.time_us = t_us;
    cur.accel_b_mps2 = f_b;
    cur.gyro_b_radps = w_b;
    if (t_us > 0) sd.propagate(s, prev, cur, dt);
    prev = cur;
  }
};

TEST(Strapdown, StaticLevelStaysPutInFloatAndDouble) {
  const double g = 9.81;
  Integrator<double> d(g);
  Integrator<float> f{float(g)};
  for (int k = 0; k <= 400 * 60; ++k) {
    d.step(Eigen::Vector3d(0, 0, g), Eigen::Vector3d::Zero(), k * 2500, 0.0025);
    f.step(Eigen::Vector3f(0, 0, float(g)), Eigen::Vector3f::Zero(), k * 2500, 0.0025f);
  }
  EXPECT_LT(d.s.pos_n_m.norm(), 1e-9);
  EXPECT_LT(f.s.pos_n_m.norm(), 2e-3);  // float: 24k additions of round-off over a minute
  EXPECT_LT(f.s.vel_n_mps.norm(), 1e-4);
}

TEST(Strapdown, ConstantYawRateGivesExactHeading) {
  const double g = 9.81, w = 0.7, dt = 0.0025;
  Integrator<double> d(g);
  const int n = 4000;
  for (int k = 0; k <= n; ++k) d.step(Eigen::Vector3d(0, 0, g), Eigen::Vector3d(0, 0, w), k * 2500, dt);
  const Eigen::Matrix3d C = d.s.q_nav_from_body.toRotationMatrix();
  const double yaw = std::atan2(C(1, 0), C(0, 0));
  const double expect = std::remainder(w * n * dt, 2 * M_PI);
  EXPECT_NEAR(yaw, expect, 1e-9);
  EXPECT_LT(d.s.pos_n_m.norm(), 1e-9);
}

TEST(Strapdown, ConstantAccelerationGivesParabola) {
  const double g = 9.81, a = 1.5, dt = 0.0025;
  Integrator<double> d(g);
  const int n = 2000;  // 5 s
  for (int k = 0; k <= n; ++k) d.step(Eigen::Vector3d(a, 0, g), Eigen::Vector3d::Zero(), k * 2500, dt);
  const double t = n * dt;
  EXPECT_NEAR(d.s.pos_n_m.x(), 0.5 * a * t * t, 1e-9);
  EXPECT_NEAR(d.s.vel_n_mps.x(), a * t, 1e-9);
  EXPECT_NEAR(d.s.pos_n_m.z(), 0.0, 1e-9);
}

// A body tumbling about a tilted axis while at rest: the accelerometer sees
// gravity rotating in the body frame. Position must stay put; this exercises
// the rotation of the specific force and the coning term.
TEST(Strapdown, TumblingAtRestDoesNotMove) {
  const double g = 9.81, dt = 0.0025;
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, 0.5).normalized();
  Integrator<double> d(g);
  for (int k = 0; k <= 4000; ++k) {
    const double t = k * dt;
    // Rate varying in time: w(t) = 2 sin(1.3 t) about `axis` (fixed axis, so
    // the true attitude is exp(axis * angle(t))).
    const double rate = 2.0 * std::sin(1.3 * t);
    const double angle = 2.0 * (1.0 - std::cos(1.3 * t)) / 1.3;
    const Eigen::Matrix3d C = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
    d.step(C.transpose() * Eigen::Vector3d(0, 0, g), rate * axis, k * 2500, dt);
  }
  EXPECT_LT(d.s.pos_n_m.norm(), 0.02);  // 10 s of tumbling at up to 2 rad/s
  const double angle_end = 2.0 * (1.0 - std::cos(1.3 * 10.0)) / 1.3;
  const Eigen::Quaterniond q_true(Eigen::AngleAxisd(angle_end, axis));
  EXPECT_LT(q_true.angularDistance(d.s.q_nav_from_body), 1e-6);
}

TEST(Strapdown, BiasIsRemovedBeforeIntegration) {
  const double g = 9.81, dt = 0.0025;
  Integrator<double> d(g);
  d.s.accel_bias_b_mps2 = Eigen::Vector3d(0.1, -0.2, 0.05);
  d.s.gyro_bias_b_radps = Eigen::Vector3d(0.01, 0.02, -0.03);
  for (int k = 0; k <= 4000; ++k)
    d.step(Eigen::Vector3d(0.1, -0.2, g + 0.05), Eigen::Vector3d(0.01, 0.02, -0.03), k * 2500, dt);
  EXPECT_LT(d.s.pos_n_m.norm(), 1e-9);
  EXPECT_LT(Eigen::Quaterniond::Identity().angularDistance(d.s.q_nav_from_body), 1e-12);
}

}  // namespace
}  // namespace magstride
