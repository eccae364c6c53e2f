// The T_c/C_c fit: Jacobians against central differences, recovery of a known
// relative-pose error on a synthetic swing past the magnetometer with the
// simulator's finite cylinder as truth (model mismatch included), and the
// rejections that keep a bad correction from being applied.
#include <cmath>
#include <cstdio>
#include <algorithm>
#include <vector>

#include <gtest/gtest.h>

#include "common/relpose/relpose_corrector.h"
#include "common/relpose/relpose_fit.h"
#include "tools/sim/magnetics.h"
#include "tools/sim/random.h"

namespace magstride {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

Matrix3d rot(const Vector3d& rv) { return quat_from_rotvec(rv).toRotationMatrix(); }

// A swing of the magnet boot past the still magnetometer boot.
struct Swing {
  SegmentBuffer<double> estimated;  // magnet track with a known error applied
  Vector3d true_T;                  // the correction that undoes it
  Matrix3d true_C;
};

// The track error: turned about the vertical through its start by err_rot's
// heading (a foot's heading error swings its track; its tilt error turns its
// magnet, not its track: RelPoseFitConfig::track_turns_about_vertical), or
// with rigid_track by all of err_rot, as the document's rigid C_c.
Swing make_swing(sim::Rng& rng, const Vector3d& err_T, const Vector3d& err_rot, double lateral_m,
                 double noise_uT, bool moving = true, bool rigid_track = false) {
  sim::CylinderMagnet cyl;
  cyl.build();
  const Vector3d ambient_sensor(18.0, -40.0, 25.0);  // Earth + anomaly + hard iron, constant
  const Matrix3d C_sensor = rot(Vector3d(0.02, -0.03, 1.2));
  const Vector3d sensor(0.0, 0.0, 0.07);
  const Matrix3d C_e = rot(err_rot);
  const Matrix3d C_track = rigid_track ? C_e : rot(Vector3d(0, 0, err_rot.z()));
  Swing sw;
  Vector3d p_true0 = Vector3d::Zero();
  const int n = 90;  // ~0.6 s at 155 Hz
  for (int i = 0; i < n; ++i) {
    const double s = double(i) / (n - 1);
    const double x = moving ? -0.45 + 0.9 * s : 0.1;
    const Vector3d p_true(x, lateral_m, 0.05 + (moving ? 0.08 * std::sin(M_PI * s) : 0.0));
    // Magnet axis towards the sensor, pitching with the swing.
    const Matrix3d C_m_true =
        rot(Vector3d(0, moving ? 0.6 * std::sin(2 * M_PI * s) : 0.0, 1.2)) * rot(Vector3d(M_PI / 2, 0, 0));
    if (i == 0) p_true0 = p_true;
    const Vector3d r_mag = C_m_true.transpose() * (sensor - p_true);
    const Vector3d b_true = C_sensor.transpose() * (C_m_true * cyl.field_uT(r_mag));
    RelPoseSample<double> smp;
    smp.sensor_pos_n_m = sensor;
    smp.C_nav_from_sensor = C_sensor;
    smp.magnet_pos_n_m = p_true0 + err_T + C_track * (p_true - p_true0);
    smp.C_nav_from_magnet = C_e * C_m_true;
    smp.field_uT = b_true + ambient_sensor +
                   Vector3d(rng.normal(noise_uT), rng.normal(noise_uT), rng.normal(noise_uT));
    sw.estimated.push(smp);
  }
  sw.true_C = C_e.transpose();
  sw.true_T = -err_T;
  return sw;
}

DipoleField<double> nominal_magnet() {
  sim::CylinderMagnet cyl;
  return DipoleField<double>(Vector3d(0, 0, cyl.moment_Am2()), Vector3d::Zero());
}
DipoleField<float> nominal_magnet_float() {
  return DipoleField<float>(nominal_magnet().moment().cast<float>(), Eigen::Vector3f::Zero());
}
// The same sample as the MCU holds it.
RelPoseSample<float> to_float(const RelPoseSample<double>& s) {
  RelPoseSample<float> t;
  t.sensor_pos_n_m = s.sensor_pos_n_m.cast<float>();
  t.C_nav_from_sensor = s.C_nav_from_sensor.cast<float>();
  t.magnet_pos_n_m = s.magnet_pos_n_m.cast<float>();
  t.C_nav_from_magnet = s.C_nav_from_magnet.cast<float>();
  t.field_uT = s.field_uT.cast<float>();
  return t;
}

// Central differences of predict(T0 + dT, exp(dth) C0) against its
// Jacobian; `predict` takes the heading increment dth_z as its last
// argument (the track-about-the-vertical model's psi follows it).
template <typename Predict>
void expect_jacobian_matches(const Swing& sw, Predict predict) {
  const Vector3d T0(0.003, -0.004, 0.002);
  const Matrix3d C0 = rot(Vector3d(0.01, 0.02, -0.015));
  for (int i = 0; i < sw.estimated.size(); i += 7) {
    Vector3d b;
    Eigen::Matrix<double, 3, 6> J;
    ASSERT_TRUE(predict(sw.estimated[i], T0, C0, 0.0, b, &J));
    Eigen::Matrix<double, 3, 6> Jn;
    const double h = 1e-6;
    for (int j = 0; j < 6; ++j) {
      Vector3d dp = Vector3d::Zero();
      dp(j % 3) = h;
      Vector3d bp, bm;
      if (j < 3) {
        predict(sw.estimated[i], T0 + dp, C0, 0.0, bp, nullptr);
        predict(sw.estimated[i], T0 - dp, C0, 0.0, bm, nullptr);
      } else {
        predict(sw.estimated[i], T0, rot(dp) * C0, dp.z(), bp, nullptr);
        predict(sw.estimated[i], T0, rot(-dp) * C0, -dp.z(), bm, nullptr);
      }
      Jn.col(j) = (bp - bm) / (2 * h);
    }
    EXPECT_LT((J - Jn).norm() / std::max(1.0, Jn.norm()), 1e-6) << "sample " << i;
  }
}

TEST(RelPoseFit, JacobianMatchesCentralDifferences) {
  sim::Rng rng(99);
  const RelPoseFit<double> fit(RelPoseFitConfig<double>(), nominal_magnet());
  const Swing sw = make_swing(rng, Vector3d(0.01, -0.02, 0.005), Vector3d(0.02, -0.01, 0.03), -0.2, 0.0);
  const Vector3d pivot = sw.estimated[0].magnet_pos_n_m;
  expect_jacobian_matches(sw, [&](const RelPoseSample<double>& s, const Vector3d& T, const Matrix3d& C, double,
                                  Vector3d& b, Eigen::Matrix<double, 3, 6>* J) {
    return fit.predict(s, pivot, T, C, b, J);
  });
}

// The same for the track turned about the vertical only: the heading psi
// follows the rotation's z increment, the attitude takes all of it.
TEST(RelPoseFit, TrackYawJacobianMatchesCentralDifferences) {
  sim::Rng rng(98);
  const RelPoseFit<double> fit(RelPoseFitConfig<double>(), nominal_magnet());
  const Swing sw = make_swing(rng, Vector3d(0.01, -0.02, 0.005), Vector3d(0.02, -0.01, 0.03), -0.2, 0.0);
  const Vector3d pivot = sw.estimated[0].magnet_pos_n_m;
  const double psi0 = -0.015;
  expect_jacobian_matches(sw, [&](const RelPoseSample<double>& s, const Vector3d& T, const Matrix3d& C, double dpsi,
                                  Vector3d& b, Eigen::Matrix<double, 3, 6>* J) {
    return fit.predict(s, pivot, T, C, psi0 + dpsi, b, J);
  });
}

void recovers_known_error(bool rigid) {
  sim::Rng rng(2026);
  RelPoseFitConfig<double> cfg;
  cfg.track_turns_about_vertical = !rigid;
  const RelPoseFit<double> fit(cfg, nominal_magnet());
  int ok = 0;
  std::vector<double> errors;
  for (int trial = 0; trial < 20; ++trial) {
    const Vector3d eT(rng.normal(0.03), rng.normal(0.03), rng.normal(0.02));
    const Vector3d eR(rng.normal(0.03), rng.normal(0.03), rng.normal(0.03));
    const Swing sw = make_swing(rng, eT, eR, -rng.uniform(0.15, 0.25), 0.4, true, rigid);
    const auto res = fit.fit(sw.estimated);
    if (res.status != FitStatus::kOk) continue;
    ++ok;
    errors.push_back((res.T_c_m - sw.true_T).norm());
    // The residual the fit leaves is the finite-magnet model error plus noise.
    EXPECT_LT(res.rms_uT, 5.0);
    // The ambient constant comes out (Earth + hard iron of the synthetic swing).
    EXPECT_LT((res.ambient_sensor_uT - Vector3d(18.0, -40.0, 25.0)).norm(), 3.0);
    // The reported position uncertainty is honest to within a factor 3.
    const double sigma = std::sqrt(res.covariance.block<3, 3>(0, 0).trace() / 3.0);
    EXPECT_LT((res.T_c_m - sw.true_T).norm(), std::max(0.003, 3.0 * 1.7 * sigma));
  }
  EXPECT_GE(ok, 18);
  std::sort(errors.begin(), errors.end());
  std::printf("%s track error, 20 swings: T_c error median %.4f m, worst %.4f m\n", rigid ? "rigid" : "heading-only",
              errors[errors.size() / 2], errors.back());
  // Measured: heading-only track error (the default model) median 1.7 mm,
  // worst 5.4 mm; rigid (the document's model on its own kind of error)
  // median 2.6 mm, worst 1.0 cm; 20 seeded swings with 2-4 cm / 2-3 deg
  // initial errors and 0.4 uT noise.
  EXPECT_LT(errors[errors.size() / 2], 0.005);
  EXPECT_LT(errors.back(), 0.025);
}

TEST(RelPoseFit, RecoversAKnownRelativePoseErrorDespiteTheFiniteMagnet) { recovers_known_error(false); }
// The document's rigid C_c on a track error of that kind.
TEST(RelPoseFit, RigidModelRecoversARigidTrackError) { recovers_known_error(true); }

TEST(RelPoseFit, AHeadingStartReachesALargeHeadingError) {
  // The corrector's heading starts (RelPoseConfig::search_heading_*): a
  // start with C_c turned by the heading error lands; a zero yaw start is
  // the plain start, to the bit.
  sim::Rng rng(515);
  const RelPoseFit<double> fit(RelPoseFitConfig<double>(), nominal_magnet());
  int landed = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const double yaw = (trial % 2 ? 1.0 : -1.0) * rng.uniform(0.10, 0.15);
    const Vector3d eT(rng.normal(0.03), rng.normal(0.03), rng.normal(0.01));
    const Swing sw = make_swing(rng, eT, Vector3d(0.0, 0.0, yaw), -rng.uniform(0.15, 0.25), 0.4);
    const auto plain = fit.fit(sw.estimated, sw.true_T, 6);
    const auto zero = fit.fit(sw.estimated, sw.true_T, 0.0, 6);
    EXPECT_EQ(plain.status, zero.status);
    EXPECT_EQ(plain.T_c_m, zero.T_c_m);
    EXPECT_EQ(plain.rot_c_rad, zero.rot_c_rad);
    const auto turned = fit.fit(sw.estimated, sw.true_T, -yaw, 6);
    if (turned.status != FitStatus::kOk) continue;
    ++landed;
    EXPECT_LT((turned.T_c_m - sw.true_T).norm(), 0.01) << "trial " << trial;
    EXPECT_NEAR(turned.rot_c_rad.z(), -yaw, 0.03) << "trial " << trial;
  }
  EXPECT_GE(landed, 9);
}

TEST(RelPoseCorrector, HeadingStartTurnsTheTrackAboutTheAnchor) {
  // A magnet track whose heading has been off by yaw since the anchor A
  // (the estimate is the truth turned about A): est_i = A + R (p_i - A),
  // i.e. make_swing's p_0 + e + R (p_i - p_0) with e = (R - I)(p_0 - A). The
  // search's heading start for the turn back, -yaw, must be the T_c that
  // undoes it, and the fit must land there from it.
  sim::Rng rng(8128);
  const RelPoseFit<double> fit(RelPoseFitConfig<double>(), nominal_magnet());
  int landed = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const double yaw = (trial % 2 ? 1.0 : -1.0) * rng.uniform(0.04, 0.12);
    const Vector3d p0(-0.45, -rng.uniform(0.15, 0.25), 0.05);  // make_swing's first true point
    const Vector3d anchor = p0 + Vector3d(-rng.uniform(2.0, 8.0), rng.normal(0.3), 0.0);
    const Matrix3d R = rot(Vector3d(0, 0, yaw));
    const Vector3d e = (R - Matrix3d::Identity()) * (p0 - anchor);
    const Swing sw = make_swing(rng, e, Vector3d(0, 0, yaw), p0.y(), 0.4);
    const Vector3d start =
        RelPoseCorrector<double>::heading_start_T_c(anchor, sw.estimated[0].magnet_pos_n_m, -yaw);
    EXPECT_LT((start - sw.true_T).norm(), 1e-9) << "trial " << trial;
    const auto r = fit.fit(sw.estimated, start, -yaw, 6);
    if (r.status != FitStatus::kOk) continue;
    ++landed;
    EXPECT_LT((r.T_c_m - sw.true_T).norm(), 0.01) << "trial " << trial;
  }
  EXPECT_GE(landed, 9);
}

TEST(RelPoseFit, RejectsAStillMagnetAndAFarOne) {
  sim::Rng rng(5);
  const RelPoseFit<double> fit(RelPoseFitConfig<double>(), nominal_magnet());
  const Swing still = make_swing(rng, Vector3d(0.02, 0, 0), Vector3d::Zero(), -0.2, 0.4, false);
  EXPECT_NE(fit.fit(still.estimated).status, FitStatus::kOk);  // a constant field says nothing
  const Swing far = make_swing(rng, Vector3d(0.02, 0, 0), Vector3d::Zero(), -1.5, 0.4);
  EXPECT_NE(fit.fit(far.estimated).status, FitStatus::kOk);
  SegmentBuffer<double> few;
  EXPECT_EQ(fit.fit(few).status, FitStatus::kTooFewSamples);
}

// A model that gives no residual at the start has its own status, not
// kTooFewSamples: variant B on readings the magnet alone explains to the bit
// (no ambient, no noise) leaves |y - b| zero, without a direction.
TEST(RelPoseFit, AFailedPredictionIsNotTooFewSamples) {
  sim::Rng rng(6);
  RelPoseFitConfig<double> cfg;
  cfg.variant = FitVariant::kGeomagneticResidual;
  const RelPoseFit<double> fit(cfg, nominal_magnet());
  const Swing sw = make_swing(rng, Vector3d::Zero(), Vector3d::Zero(), -0.2, 0.0);
  const Vector3d pivot = sw.estimated[0].magnet_pos_n_m;
  SegmentBuffer<double> exact;
  for (int i = 0; i < sw.estimated.size(); ++i) {
    RelPoseSample<double> s = sw.estimated[i];
    ASSERT_TRUE(fit.predict(s, pivot, Vector3d::Zero(), Matrix3d::Identity(), s.field_uT, nullptr));
    exact.push(s);
  }
  const auto r = fit.fit(exact);
  EXPECT_EQ(r.status, FitStatus::kPredictionFailed);
  EXPECT_EQ(r.used_samples, exact.size());
}

TEST(RelPoseFit, FloatMatchesDouble) {
  sim::Rng rng(8);
  const Swing sw = make_swing(rng, Vector3d(0.02, -0.01, 0.01), Vector3d(0.01, 0.02, -0.02), -0.2, 0.4);
  const RelPoseFit<double> fd(RelPoseFitConfig<double>(), nominal_magnet());
  const RelPoseFit<float> ff(RelPoseFitConfig<float>(), nominal_magnet_float());
  SegmentBuffer<float> sf;
  for (int i = 0; i < sw.estimated.size(); ++i) sf.push(to_float(sw.estimated[i]));
  const auto rd = fd.fit(sw.estimated);
  const auto rf = ff.fit(sf);
  ASSERT_EQ(rd.status, FitStatus::kOk);
  ASSERT_EQ(rf.status, FitStatus::kOk);
  EXPECT_LT((rd.T_c_m - rf.T_c_m.cast<double>()).norm(), 5e-4);
}

// METHOD.md step 4: the magnetometer boot swings past the still magnet boot,
// turning through the Earth field (ambient R_s' e + o, not constant). The
// error is on the sensor's track (as the INS makes it); the fit's correction
// of the magnet, inverted, must put the sensor back.
struct SensorSwing {
  SegmentBuffer<double> estimated{SegmentKind::kSensorMoving};
  std::vector<Vector3d> true_sensor;
  std::vector<Matrix3d> true_C_sensor;
};

SensorSwing make_sensor_swing(sim::Rng& rng, const Vector3d& err_T, const Vector3d& err_rot, double lateral_m,
                              double noise_uT, const Vector3d& earth_n_uT, const Vector3d& hard_iron_uT) {
  sim::CylinderMagnet cyl;
  cyl.build();
  const Matrix3d C_e = rot(err_rot);
  const Vector3d magnet(0.1, lateral_m, 0.03);
  const Matrix3d C_m = rot(Vector3d(0, 0, 1.2)) * rot(Vector3d(M_PI / 2, 0, 0));
  SensorSwing sw;
  const int n = 90;
  Vector3d s0 = Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const double f = double(i) / (n - 1);
    const Vector3d s_true(-0.45 + 0.9 * f, 0.0, 0.06 + 0.08 * std::sin(M_PI * f));
    // The foot pitches through the swing (toe-off up, heel-strike down).
    const Matrix3d C_s_true = rot(Vector3d(0.02, 0.7 * std::sin(2 * M_PI * f), 0.1));
    if (i == 0) s0 = s_true;
    const Vector3d b = C_s_true.transpose() * (C_m * cyl.field_uT(C_m.transpose() * (s_true - magnet)));
    RelPoseSample<double> smp;
    smp.sensor_pos_n_m = s0 + err_T + C_e * (s_true - s0);
    smp.C_nav_from_sensor = C_e * C_s_true;
    smp.magnet_pos_n_m = magnet;
    smp.C_nav_from_magnet = C_m;
    smp.field_uT = b + C_s_true.transpose() * earth_n_uT + hard_iron_uT +
                   Vector3d(rng.normal(noise_uT), rng.normal(noise_uT), rng.normal(noise_uT));
    sw.estimated.push(smp);
    sw.true_sensor.push_back(s_true);
    sw.true_C_sensor.push_back(C_s_true);
  }
  return sw;
}

// Step 3 with a standing foot that is not still: the magnetometer boot rolls
// toe-down by 0.04 rad through the segment (the real feet's median a stance,
// docs/simulator.md), its attitude tracked (the gyro sees the roll), so the
// Earth field turns in sensor axes by ~2 uT while the hard iron does not.
// The turning ambient (RelPoseFitConfig::still_sensor_turns, the default)
// recovers the relative pose; one constant takes the Earth field's turn for
// magnet signal. Same swings, same seed, both models.
TEST(RelPoseFit, StepThreeAmbientTurnsWithARollingSensor) {
  sim::CylinderMagnet cyl;
  cyl.build();
  const Vector3d earth(2.0, 19.0, -46.2), hard_iron(12.0, -30.0, 8.0);
  const Vector3d sensor(0.0, 0.0, 0.07);
  const DipoleField<double> magnet_d = nominal_magnet();
  const DipoleField<float> magnet_f = nominal_magnet_float();
  struct Outcome {
    double median_err_d = 0, median_err_f = 0;  // T_c error, m (1 m for a rejected fit)
    int ok_d = 0, ok_f = 0;
    double worst_float_gap_m = 0;               // |T_c float - T_c double| where both are ok
  };
  auto run = [&](bool turns, double roll_rad) {
    sim::Rng rng(777);
    RelPoseFitConfig<double> cfg;
    cfg.still_sensor_turns = turns;
    RelPoseFitConfig<float> cfg_f;
    cfg_f.still_sensor_turns = turns;
    const RelPoseFit<double> fit(cfg, magnet_d);
    const RelPoseFit<float> fit_f(cfg_f, magnet_f);
    std::vector<double> err, err_f;
    Outcome o;
    for (int trial = 0; trial < 40; ++trial) {
      const Vector3d eT(rng.normal(0.03), rng.normal(0.03), rng.normal(0.02));
      const double eyaw = rng.normal(0.03);
      const double lateral = -rng.uniform(0.15, 0.25);
      const double heading = rng.uniform(-M_PI, M_PI);
      SegmentBuffer<double> seg(SegmentKind::kSensorStill);
      SegmentBuffer<float> seg_f(SegmentKind::kSensorStill);
      const int n = 90;
      Vector3d p0 = Vector3d::Zero();
      for (int i = 0; i < n; ++i) {
        const double u = double(i) / (n - 1);
        // The sensor foot pitches about its own lateral axis (C2 ramp).
        const Matrix3d C_s = rot(Vector3d(0, 0, heading)) * rot(Vector3d(0, roll_rad * u * u * (3 - 2 * u), 0));
        const Vector3d p_true(-0.45 + 0.9 * u, lateral, 0.05 + 0.08 * std::sin(M_PI * u));
        const Matrix3d C_m = rot(Vector3d(0, 0.6 * std::sin(2 * M_PI * u), 1.2)) * rot(Vector3d(M_PI / 2, 0, 0));
        if (i == 0) p0 = p_true;
        RelPoseSample<double> smp;
        smp.sensor_pos_n_m = sensor;
        smp.C_nav_from_sensor = C_s;
        smp.magnet_pos_n_m = p0 + eT + rot(Vector3d(0, 0, eyaw)) * (p_true - p0);
        smp.C_nav_from_magnet = rot(Vector3d(0, 0, eyaw)) * C_m;
        smp.field_uT = C_s.transpose() * (C_m * cyl.field_uT(C_m.transpose() * (sensor - p_true))) +
                       C_s.transpose() * earth + hard_iron +
                       Vector3d(rng.normal(0.4), rng.normal(0.4), rng.normal(0.4));
        seg.push(smp);
        seg_f.push(to_float(smp));
      }
      const auto res = fit.fit(seg);
      const auto res_f = fit_f.fit(seg_f);
      const bool ok = res.status == FitStatus::kOk, ok_f = res_f.status == FitStatus::kOk;
      o.ok_d += ok;
      o.ok_f += ok_f;
      err.push_back(ok ? (res.T_c_m + eT).norm() : 1.0);
      err_f.push_back(ok_f ? (res_f.T_c_m.cast<double>() + eT).norm() : 1.0);
      if (ok && ok_f)
        o.worst_float_gap_m = std::max(o.worst_float_gap_m, (res_f.T_c_m.cast<double>() - res.T_c_m).norm());
    }
    std::sort(err.begin(), err.end());
    std::sort(err_f.begin(), err_f.end());
    o.median_err_d = err[err.size() / 2];
    o.median_err_f = err_f[err_f.size() / 2];
    return o;
  };
  const Outcome turning = run(true, 0.04), constant = run(false, 0.04);
  const Outcome turning_still = run(true, 0.0), constant_still = run(false, 0.0);
  std::printf("rolling sensor, T_c error median: turning ambient %.4f m (float %.4f), constant %.4f m; "
              "still sensor: %.4f m, %.4f m; fits ok (double/float) turning %d/%d, still %d/%d of 40; "
              "float against double, worst %.2e m rolling, %.2e m still\n",
              turning.median_err_d, turning.median_err_f, constant.median_err_d, turning_still.median_err_d,
              constant_still.median_err_d, turning.ok_d, turning.ok_f, turning_still.ok_d, turning_still.ok_f,
              turning.worst_float_gap_m, turning_still.worst_float_gap_m);
  EXPECT_LT(turning.median_err_d, 0.005);
  EXPECT_LT(turning.median_err_d, 0.5 * constant.median_err_d);
  // On a truly still sensor the two models agree (e is then not determined:
  // the ridge gives it to the hard iron, which is the constant).
  EXPECT_NEAR(turning_still.median_err_d, constant_still.median_err_d, 0.001);
  // In float, as on the MCU, the same fits pass and land where double's do.
  // The first form of this model (e and o with the e block as wsum I less
  // the o block's share) left a pivot of a few float epsilons for a sensor
  // that barely turns: 10 of 300 such fits failed in float, and some passed
  // with rms 0 and T_c 5-10 cm off.
  for (const Outcome* o : {&turning, &turning_still}) {
    EXPECT_EQ(o->ok_f, o->ok_d);
    EXPECT_LT(o->worst_float_gap_m, 1e-3);
  }
}

TEST(RelPoseFit, Step4RecoversTheSensorFootsErrorInTheEarthField) {
  sim::Rng rng(4242);
  const RelPoseFit<double> fit(RelPoseFitConfig<double>(), nominal_magnet());
  const Vector3d earth(2.0, 19.0, -46.2), hard_iron(12.0, -30.0, 8.0);
  int ok = 0;
  std::vector<double> pos_err, yaw_err;
  for (int trial = 0; trial < 20; ++trial) {
    const Vector3d eT(rng.normal(0.03), rng.normal(0.03), rng.normal(0.02));
    const Vector3d eR(rng.normal(0.02), rng.normal(0.02), rng.normal(0.04));
    const SensorSwing sw = make_sensor_swing(rng, eT, eR, -rng.uniform(0.15, 0.25), 0.4, earth, hard_iron);
    const auto res = fit.fit(sw.estimated);
    EXPECT_EQ(res.kind, SegmentKind::kSensorMoving);
    if (res.status != FitStatus::kOk) continue;
    ++ok;
    // The magnet moved by G, so the sensor by G^-1 (CorrectionGeometry::pose_measurement).
    const Matrix3d CT = rot(res.rot_c_rad).transpose();
    const int mid = sw.estimated.size() / 2;
    const Vector3d s_fix = res.pivot_n_m + CT * (sw.estimated[mid].sensor_pos_n_m - res.pivot_n_m - res.T_c_m);
    pos_err.push_back((s_fix - sw.true_sensor[size_t(mid)]).norm());
    const Matrix3d dR = (CT * sw.estimated[mid].C_nav_from_sensor) * sw.true_C_sensor[size_t(mid)].transpose();
    yaw_err.push_back(std::fabs(rotvec_from_quat(Eigen::Quaterniond(dR)).z()));
    EXPECT_LT(res.rms_uT, 1.0) << "trial " << trial;
    // The ambient the fit found explains the true one at every sample (e
    // and the hard iron separately are not determined along the swing's
    // pitch axis, where the ridge gives the share to the hard iron).
    double worst = 0;
    for (int i = 0; i < sw.estimated.size(); ++i) {
      const Vector3d fitted =
          sw.estimated[i].C_nav_from_sensor.transpose() * res.ambient_nav_uT + res.ambient_sensor_uT;
      const Vector3d truth = sw.true_C_sensor[size_t(i)].transpose() * earth + hard_iron;
      worst = std::max(worst, (fitted - truth).norm());
    }
    EXPECT_LT(worst, 1.5) << "trial " << trial;
  }
  EXPECT_GE(ok, 18);
  std::sort(pos_err.begin(), pos_err.end());
  std::sort(yaw_err.begin(), yaw_err.end());
  EXPECT_LT(pos_err[pos_err.size() / 2], 0.005);
  // Measured: position 3.1 mm median (9.9 mm worst), yaw 0.014 rad median
  // (0.027 worst): the rotation prior (0.05 rad) holds back part of the
  // 0.04 rad yaw errors drawn here.
  EXPECT_LT(yaw_err[yaw_err.size() / 2], 0.02);
  std::printf("step 4, 20 swings: position error median %.4f m max %.4f m, yaw error median %.4f rad max %.4f\n",
              pos_err[pos_err.size() / 2], pos_err.back(), yaw_err[yaw_err.size() / 2], yaw_err.back());
}

TEST(SegmentBuffer, LongSegmentsAreThinnedNotOverrun) {
  SegmentBuffer<float> b;
  RelPoseSample<float> s;
  for (int i = 0; i < 1000; ++i) {
    s.field_uT.x() = float(i);
    b.push(s);
  }
  EXPECT_LE(b.size(), SegmentBuffer<float>::kCapacity);
  EXPECT_GE(b.size(), SegmentBuffer<float>::kCapacity / 2);
  EXPECT_EQ(b[0].field_uT.x(), 0.0f);                      // the start is kept
  EXPECT_GT(b[b.size() - 1].field_uT.x(), 1000.0f - float(b.stride()) - 1.0f);  // and the end
}

}  // namespace
}  // namespace magstride
