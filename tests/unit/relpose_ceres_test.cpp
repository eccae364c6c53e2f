// The independent check of the fixed-iteration T_c/C_c fit: the same cost
//   J = sum_i rho_k( |sqrt(info_i)/sigma (y_i - b_i(T_c, C_c) - c)|^2 ) + |rot|^2 / prior^2
// (Huber rho at k sigma, the ambient c explicit instead of eliminated, C_c =
// exp([rot x]); the track turned by C_c about p_0 (rigid) or about the
// vertical by rot's z, the default) minimised by Ceres with automatic
// differentiation to full convergence, on random segments; the firmware's 6
// Levenberg-Marquardt iterations must land within 0.15 of their own 1-sigma
// of Ceres' optimum.
#include <algorithm>
#include <cmath>
#include <vector>
#include <random>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <gtest/gtest.h>

#include "common/relpose/relpose_fit.h"
#include "tests/support/test_seeds.h"

namespace magstride {
namespace {

constexpr double kMoment = 3.3;  // A m^2, the boot magnet

template <typename S>
Eigen::Matrix<S, 3, 1> dipole(const Eigen::Matrix<S, 3, 1>& r) {
  const S d2 = r.squaredNorm();
  using std::sqrt;
  const S d = sqrt(d2);
  const Eigen::Matrix<S, 3, 1> m(S(0), S(0), S(kMoment));
  return S(0.1) * (S(3) * m.dot(r) / (d2 * d2 * d) * r - m / (d2 * d));
}

// rigid: the track turns with C_c about p_0 (the document's model); else
// only about the vertical, by rot's z (RelPoseFitConfig::track_turns_about_vertical).
struct SampleCost {
  SampleCost(const RelPoseSample<double>& s, const Eigen::Vector3d& pivot, double scale, bool rigid = false)
      : s_(s), pivot_(pivot), scale_(scale), rigid_(rigid) {}
  template <typename S>
  bool operator()(const S* T_c, const S* rot, const S* ambient, S* res) const {
    S Rrow[9];
    ceres::AngleAxisToRotationMatrix(rot, ceres::RowMajorAdapter3x3(Rrow));
    Eigen::Matrix<S, 3, 3> C;
    C << Rrow[0], Rrow[1], Rrow[2], Rrow[3], Rrow[4], Rrow[5], Rrow[6], Rrow[7], Rrow[8];
    const Eigen::Matrix<S, 3, 1> T(T_c[0], T_c[1], T_c[2]);
    const Eigen::Matrix<S, 3, 1> pv = pivot_.cast<S>();
    Eigen::Matrix<S, 3, 3> C_track = C;
    if (!rigid_) {
      using std::cos;
      using std::sin;
      C_track << cos(rot[2]), -sin(rot[2]), S(0), sin(rot[2]), cos(rot[2]), S(0), S(0), S(0), S(1);
    }
    const Eigen::Matrix<S, 3, 1> p = pv + C_track * (s_.magnet_pos_n_m.cast<S>() - pv) + T;
    const Eigen::Matrix<S, 3, 3> Q = C * s_.C_nav_from_magnet.cast<S>();
    const Eigen::Matrix<S, 3, 1> B = dipole<S>(Q.transpose() * (s_.sensor_pos_n_m.cast<S>() - p));
    const Eigen::Matrix<S, 3, 1> b = s_.C_nav_from_sensor.transpose().cast<S>() * (Q * B);
    for (int i = 0; i < 3; ++i) res[i] = S(scale_) * (S(s_.field_uT(i)) - b(i) - ambient[i]);
    return true;
  }
  RelPoseSample<double> s_;
  Eigen::Vector3d pivot_;
  double scale_;
  bool rigid_;
};

// A zero-mean prior on a 3-vector, w = 1/sigma: the rotation's, and the
// step-4 ridge on e.
struct PriorCost {
  explicit PriorCost(double w) : w_(w) {}
  template <typename S>
  bool operator()(const S* x, S* res) const {
    for (int i = 0; i < 3; ++i) res[i] = S(w_) * x[i];
    return true;
  }
  double w_;
};

// Ceres to full convergence (the reference the fixed-iteration fit is held to).
ceres::Solver::Summary solve_to_convergence(ceres::Problem& problem) {
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 200;
  so.function_tolerance = 1e-14;
  so.gradient_tolerance = 1e-14;
  so.parameter_tolerance = 1e-14;
  ceres::Solver::Summary sum;
  ceres::Solve(so, &problem, &sum);
  return sum;
}

Eigen::Matrix3d rot_of(const Eigen::Vector3d& rv) {
  const double a = rv.norm();
  return a < 1e-12 ? Eigen::Matrix3d::Identity() : Eigen::AngleAxisd(a, rv / a).toRotationMatrix();
}

// A right-foot stance while the left foot swings past, as the navigation
// would log it (with the relative pose error T_true/rot_true in it), and
// readings from the true poses: dipole + ambient + noise.
SegmentBuffer<double> random_segment(std::mt19937_64& rng, Eigen::Vector3d& T_true, Eigen::Vector3d& rot_true,
                                     bool clean = false, bool rigid = false) {
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(-1, 1);
  SegmentBuffer<double> seg;
  T_true = Eigen::Vector3d(0.03 * ud(rng), 0.03 * ud(rng), 0.01 * ud(rng));
  rot_true = Eigen::Vector3d(0.02 * ud(rng), 0.02 * ud(rng), 0.05 * ud(rng));
  const Eigen::Matrix3d C_true = rot_of(rot_true);
  const Eigen::Matrix3d C_sensor = rot_of(Eigen::Vector3d(0.05 * nd(rng), 0.05 * nd(rng), ud(rng)));
  const Eigen::Vector3d sensor(0, 0, 0.05);
  const Eigen::Vector3d ambient(20 + 5 * nd(rng), 5 * nd(rng), -44 + 5 * nd(rng));
  const double y0 = 0.12 + 0.05 * ud(rng), x0 = -0.35 - 0.1 * ud(rng), x1 = 0.35 + 0.1 * ud(rng);
  const int n = 120 + static_cast<int>(40 * ud(rng));
  Eigen::Vector3d pivot = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const double t = double(i) / (n - 1);
    RelPoseSample<double> s;
    s.sensor_pos_n_m = sensor;
    s.C_nav_from_sensor = C_sensor;
    s.magnet_pos_n_m = Eigen::Vector3d(x0 + (x1 - x0) * t, y0, 0.04 + 0.08 * std::sin(M_PI * t));
    s.C_nav_from_magnet = rot_of(Eigen::Vector3d(0, 0.6 * std::sin(2 * M_PI * t), 0)) *
                          rot_of(Eigen::Vector3d(M_PI / 2, 0, 0));  // moment across the foot
    if (i == 0) pivot = s.magnet_pos_n_m;
    const Eigen::Matrix3d C_track = rigid ? C_true : rot_of(Eigen::Vector3d(0, 0, rot_true.z()));
    const Eigen::Vector3d p_true = pivot + C_track * (s.magnet_pos_n_m - pivot) + T_true;
    const Eigen::Matrix3d Q_true = C_true * s.C_nav_from_magnet;
    const Eigen::Vector3d B = dipole<double>(Q_true.transpose() * (s.sensor_pos_n_m - p_true));
    s.field_uT = C_sensor.transpose() * (Q_true * B) + ambient;
    if (!clean) {
      s.field_uT += 0.5 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
      if (rng() % 40 == 0) s.field_uT += Eigen::Vector3d(30, -20, 10);  // an outlier now and then
    }
    seg.push(s);
  }
  return seg;
}

void lands_on_ceres_optimum(bool rigid, uint64_t seed) {
  RelPoseFitConfig<double> cfg;
  cfg.track_turns_about_vertical = !rigid;
  if (getenv("RELPOSE_ITER")) cfg.iterations = atoi(getenv("RELPOSE_ITER"));
  const RelPoseFit<double> fit(cfg, DipoleField<double>(Eigen::Vector3d(0, 0, kMoment), Eigen::Vector3d::Zero()));
  std::mt19937_64 rng(seed);
  std::printf("segments from seed %llu\n", static_cast<unsigned long long>(seed));
  // Segments until 30 are compared (the fit rejects 45-70 % of these random
  // ones itself: weak geometry, outliers), at most 240: with a fixed 60 the
  // count fell to 13 on one seed in a few hundred (1522448901402216619).
  int compared = 0, trials = 0;
  double worst_T = 0, worst_rot = 0;
  for (int trial = 0; trial < 240 && compared < 30; ++trial) {
    ++trials;
    Eigen::Vector3d T_true, rot_true;
    const SegmentBuffer<double> seg = random_segment(rng, T_true, rot_true, false, rigid);
    const RelPoseFitResult<double> r = fit.fit(seg);
    if (r.status != FitStatus::kOk) continue;

    // The fit's own sample weights (model error grows with |B|), at the
    // uncorrected pose, as the fit computes them.
    ceres::Problem problem;
    double T_c[3] = {0, 0, 0}, rot[3] = {0, 0, 0}, amb[3] = {0, 0, 0};
    for (int i = 0; i < seg.size(); ++i) {
      Eigen::Vector3d b;
      if (!fit.predict(seg[i], r.pivot_n_m, Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity(), b, nullptr)) continue;
      const double rel = cfg.model_rel_error * b.norm() / cfg.noise_uT;
      const double scale = std::sqrt(1.0 / (1.0 + rel * rel)) / cfg.noise_uT;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<SampleCost, 3, 3, 3, 3>(
                                   new SampleCost(seg[i], r.pivot_n_m, scale, rigid)),
                               new ceres::HuberLoss(cfg.huber_k), T_c, rot, amb);
    }
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PriorCost, 3, 3>(new PriorCost(1.0 / cfg.prior_rot_rad)),
                             nullptr, rot);
    const ceres::Solver::Summary sum = solve_to_convergence(problem);
    ASSERT_TRUE(sum.IsSolutionUsable()) << sum.BriefReport();

    double c_opt = 0, c_fit = 0;
    problem.Evaluate(ceres::Problem::EvaluateOptions(), &c_opt, nullptr, nullptr, nullptr);
    double keep[9];
    for (int i = 0; i < 3; ++i) keep[i] = T_c[i], keep[3 + i] = rot[i], keep[6 + i] = amb[i];
    for (int i = 0; i < 3; ++i) T_c[i] = r.T_c_m(i), rot[i] = r.rot_c_rad(i), amb[i] = r.ambient_sensor_uT(i);
    problem.Evaluate(ceres::Problem::EvaluateOptions(), &c_fit, nullptr, nullptr, nullptr);
    for (int i = 0; i < 3; ++i) T_c[i] = keep[i], rot[i] = keep[3 + i], amb[i] = keep[6 + i];
    if (getenv("RELPOSE_CERES_VERBOSE"))
      std::printf("trial %d: cost fit %.3f ceres %.3f | dT %.2f mm drot %.2f mrad | it %d | true T %.3f rot %.3f\n", trial, c_fit, c_opt,
                  1e3 * (r.T_c_m - Eigen::Vector3d(T_c[0], T_c[1], T_c[2])).norm(),
                  1e3 * (r.rot_c_rad - Eigen::Vector3d(rot[0], rot[1], rot[2])).norm(), r.iterations, T_true.norm(), rot_true.norm());
    const Eigen::Vector3d dT = r.T_c_m - Eigen::Vector3d(T_c[0], T_c[1], T_c[2]);
    const Eigen::Vector3d drot = r.rot_c_rad - Eigen::Vector3d(rot[0], rot[1], rot[2]);
    for (int i = 0; i < 3; ++i) {
      const double sT = std::sqrt(r.covariance(i, i)), sR = std::sqrt(r.covariance(3 + i, 3 + i));
      worst_T = std::max(worst_T, std::fabs(dT(i)) / sT);
      worst_rot = std::max(worst_rot, std::fabs(drot(i)) / sR);
    }
    ++compared;
  }
  std::printf("%s: %d of %d segments compared: worst |fit - Ceres| = %.3f sigma (T_c), %.3f sigma (rotation)\n",
              rigid ? "rigid" : "track about the vertical", compared, trials, worst_T, worst_rot);
  EXPECT_GE(compared, 30);  // the rest the fit itself rejects (weak geometry, outliers): not compared
  // Measured over 15 runs of 6 iterations: rigid worst 0.000 sigma (T_c and
  // rotation: since the fit's prior is on C_c's rotation vector, as here);
  // track about the vertical 0.003 (T_c) and 0.029 sigma (rotation), its
  // heading's Jacobian being the increment's.
  EXPECT_LT(worst_T, 0.15);
  EXPECT_LT(worst_rot, 0.15);
}

// Seeds (tests/support/test_seeds.h): one ordinary, and the seed on which a
// fixed 60 segments gave only 13 comparisons (above; now 30 of 108), for
// both track models. Seeds 1-300 swept (tools/sweep-tests): no failure.
class RelPoseFitCeres : public ::testing::TestWithParam<uint64_t> {};
INSTANTIATE_TEST_SUITE_P(Seeds, RelPoseFitCeres, ::testing::ValuesIn(testing::test_seeds({1})), testing::seed_name);
MAGSTRIDE_KNOWN_SEEDS_SUITE(RelPoseFitCeresKnownSeeds, RelPoseFitCeres, 1522448901402216619u);

TEST_P(RelPoseFitCeres, FixedIterationFitLandsOnCeresOptimum) { lands_on_ceres_optimum(false, GetParam()); }
TEST_P(RelPoseFitCeres, RigidFitLandsOnCeresOptimum) { lands_on_ceres_optimum(true, GetParam()); }
TEST_P(RelPoseFitCeresKnownSeeds, FixedIterationFitLandsOnCeresOptimum) { lands_on_ceres_optimum(false, GetParam()); }
TEST_P(RelPoseFitCeresKnownSeeds, RigidFitLandsOnCeresOptimum) { lands_on_ceres_optimum(true, GetParam()); }

}  // namespace
}  // namespace magstride

namespace magstride {
namespace {

// Variant B (geomagnetic residual) on noise-free random segments: it must
// find the geomagnetic magnitude it eliminates, and return finite results.
// Its pose is reported, not asserted: B sees the magnet only through the
// field's magnitude, which leaves the 6 dof ill-conditioned (measured on
// these segments: median 11-18 mm from the truth, against 1.4-2.0 mm for A,
// from ~22 mm uncorrected; tools/accuracy's figures are in docs/relpose-fit.md).
// Two fixed seeds (tests/support/test_seeds.h); the CI run that met 5.4 uT
// (below) printed no seed, and seeds 1-300 swept found none failing.
class RelPoseFitVariantB : public ::testing::TestWithParam<uint64_t> {};
INSTANTIATE_TEST_SUITE_P(Seeds, RelPoseFitVariantB, ::testing::ValuesIn(testing::test_seeds({1, 2})),
                         testing::seed_name);

TEST_P(RelPoseFitVariantB, FindsTheGeomagneticMagnitudeOnCleanSegments) {
  const uint64_t seed = GetParam();
  std::mt19937_64 rng(seed);
  std::printf("variant-B segments from seed %llu\n", static_cast<unsigned long long>(seed));
  std::vector<double> mag_err;
  RelPoseFitConfig<double> cfg_a, cfg_b;
  cfg_b.variant = FitVariant::kGeomagneticResidual;
  const DipoleField<double> dip(Eigen::Vector3d(0, 0, kMoment), Eigen::Vector3d::Zero());
  const RelPoseFit<double> fit_a(cfg_a, dip), fit_b(cfg_b, dip);
  std::vector<double> err_a, err_b;
  for (int trial = 0; trial < 40; ++trial) {
    Eigen::Vector3d T_true, rot_true;
    const SegmentBuffer<double> seg = random_segment(rng, T_true, rot_true, true);
    const RelPoseFitResult<double> a = fit_a.fit(seg), b = fit_b.fit(seg);
    if (b.status == FitStatus::kTooFewSamples || b.status == FitStatus::kPredictionFailed) continue;
    ASSERT_TRUE(b.T_c_m.allFinite() && b.rot_c_rad.allFinite());
    // The ambient of variant A is the field vector; B's is its magnitude.
    if (a.status == FitStatus::kOk) {
      mag_err.push_back(std::fabs(b.ambient_sensor_uT.x() - a.ambient_sensor_uT.norm()));
      err_a.push_back((a.T_c_m - T_true).norm());
    }
    err_b.push_back((b.T_c_m - T_true).norm());
  }
  ASSERT_GE(err_a.size(), 10u);
  // Where B's pose is centimetres off, its constant absorbs some magnet
  // field: held on the median, and loosely on the worst. Measured over 150
  // runs: median at most 0.07 uT, worst 4.3 uT (one CI run met 5.4 uT where
  // the bound had been 5 on every segment).
  std::sort(mag_err.begin(), mag_err.end());
  std::printf("|B's constant - |A's ambient||: median %.2f uT, worst %.2f uT\n", mag_err[mag_err.size() / 2],
              mag_err.back());
  EXPECT_LT(mag_err[mag_err.size() / 2], 2.0);
  EXPECT_LT(mag_err.back(), 15.0);
  std::sort(err_a.begin(), err_a.end());
  std::sort(err_b.begin(), err_b.end());
  std::printf("median |T_c - T_true|: variant A %.1f mm (%zu), variant B %.1f mm (%zu)\n",
              1e3 * err_a[err_a.size() / 2], err_a.size(), 1e3 * err_b[err_b.size() / 2], err_b.size());
}

}  // namespace
}  // namespace magstride

namespace magstride {
namespace {

// Step 4: the sensor swings past the still magnet, its ambient R_s' e + o.
// The same check with e and o explicit parameters (the fixed-iteration fit
// eliminates them) and the fit's ridge on e as a residual.
struct MovingSampleCost {
  MovingSampleCost(const RelPoseSample<double>& s, const Eigen::Vector3d& pivot, double scale)
      : base_(s, pivot, scale) {}
  template <typename S>
  bool operator()(const S* T_c, const S* rot, const S* e, const S* o, S* res) const {
    // The magnet's field part from SampleCost with a zero constant, then the
    // turning Earth field and the hard iron.
    const S zero[3] = {S(0), S(0), S(0)};
    if (!base_(T_c, rot, zero, res)) return false;
    const Eigen::Matrix<S, 3, 1> ev(e[0], e[1], e[2]);
    const Eigen::Matrix<S, 3, 1> amb = base_.s_.C_nav_from_sensor.transpose().cast<S>() * ev;
    for (int i = 0; i < 3; ++i) res[i] -= S(base_.scale_) * (amb(i) + o[i]);
    return true;
  }
  SampleCost base_;
};

SegmentBuffer<double> random_sensor_swing(std::mt19937_64& rng) {
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(-1, 1);
  SegmentBuffer<double> seg(SegmentKind::kSensorMoving);
  const Eigen::Vector3d T_err(0.03 * ud(rng), 0.03 * ud(rng), 0.01 * ud(rng));
  const Eigen::Matrix3d C_err = rot_of(Eigen::Vector3d(0.02 * ud(rng), 0.02 * ud(rng), 0.05 * ud(rng)));
  const Eigen::Vector3d earth(20 + 5 * nd(rng), 5 * nd(rng), -44 + 5 * nd(rng));
  const Eigen::Vector3d hard_iron(15 * nd(rng), 15 * nd(rng), 15 * nd(rng));
  const Eigen::Vector3d magnet(0.05 * ud(rng), 0.12 + 0.05 * ud(rng), 0.03);
  const Eigen::Matrix3d C_m = rot_of(Eigen::Vector3d(0, 0, 0.2 * ud(rng))) * rot_of(Eigen::Vector3d(M_PI / 2, 0, 0));
  const double x0 = -0.35 - 0.1 * ud(rng), x1 = 0.35 + 0.1 * ud(rng), yaw = 0.1 * ud(rng);
  const int n = 100 + static_cast<int>(20 * ud(rng));
  Eigen::Vector3d s0 = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const double t = double(i) / (n - 1);
    const Eigen::Vector3d s_true(x0 + (x1 - x0) * t, 0.0, 0.05 + 0.08 * std::sin(M_PI * t));
    const Eigen::Matrix3d C_s_true = rot_of(Eigen::Vector3d(0.03 * std::sin(M_PI * t), 0.7 * std::sin(2 * M_PI * t), yaw));
    if (i == 0) s0 = s_true;
    RelPoseSample<double> s;
    s.sensor_pos_n_m = s0 + T_err + C_err * (s_true - s0);
    s.C_nav_from_sensor = C_err * C_s_true;
    s.magnet_pos_n_m = magnet;
    s.C_nav_from_magnet = C_m;
    const Eigen::Vector3d B = C_m * dipole<double>(C_m.transpose() * (s_true - magnet));
    s.field_uT = C_s_true.transpose() * (B + earth) + hard_iron + 0.5 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
    if (rng() % 40 == 0) s.field_uT += Eigen::Vector3d(30, -20, 10);
    seg.push(s);
  }
  return seg;
}

TEST_P(RelPoseFitCeres, Step4FitLandsOnCeresOptimum) {
  RelPoseFitConfig<double> cfg;
  const RelPoseFit<double> fit(cfg, DipoleField<double>(Eigen::Vector3d(0, 0, kMoment), Eigen::Vector3d::Zero()));
  const uint64_t seed = GetParam();
  std::mt19937_64 rng(seed);
  std::printf("step-4 segments from seed %llu\n", static_cast<unsigned long long>(seed));
  int compared = 0, passed = 0;
  double worst_T = 0, worst_rot = 0, worst_T_refused = 0, worst_rot_refused = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const SegmentBuffer<double> seg = random_sensor_swing(rng);
    const RelPoseFitResult<double> r = fit.fit(seg);
    // Compared also where the fit's rms gate refused it (the outliers here
    // push the Huber-weighted rms past 2 sigma on about half the segments):
    // what is checked is the minimiser, not the gate.
    if (r.status != FitStatus::kOk && r.status != FitStatus::kLargeResidual) continue;
    ceres::Problem problem;
    double T_c[3] = {0, 0, 0}, rot[3] = {0, 0, 0}, e[3] = {0, 0, 0}, o[3] = {0, 0, 0};
    double info_sum = 0;
    for (int i = 0; i < seg.size(); ++i) {
      Eigen::Vector3d b;
      if (!fit.predict(seg[i], r.pivot_n_m, Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity(), b, nullptr)) continue;
      const double rel = cfg.model_rel_error * b.norm() / cfg.noise_uT;
      const double info = 1.0 / (1.0 + rel * rel);
      info_sum += info;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<MovingSampleCost, 3, 3, 3, 3, 3>(
                                   new MovingSampleCost(seg[i], r.pivot_n_m, std::sqrt(info) / cfg.noise_uT)),
                               new ceres::HuberLoss(cfg.huber_k), T_c, rot, e, o);
    }
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PriorCost, 3, 3>(new PriorCost(1.0 / cfg.prior_rot_rad)),
                             nullptr, rot);
    // The fit's ridge, 1e-6 of the weighted sample count, on e (relpose_fit.cpp).
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PriorCost, 3, 3>(
                                 new PriorCost(std::sqrt(1e-6 * info_sum) / cfg.noise_uT)),
                             nullptr, e);
    const ceres::Solver::Summary sum = solve_to_convergence(problem);
    ASSERT_TRUE(sum.IsSolutionUsable()) << sum.BriefReport();
    const Eigen::Vector3d dT = r.T_c_m - Eigen::Vector3d(T_c[0], T_c[1], T_c[2]);
    const Eigen::Vector3d drot = r.rot_c_rad - Eigen::Vector3d(rot[0], rot[1], rot[2]);
    const bool ok = r.status == FitStatus::kOk;
    for (int i = 0; i < 3; ++i) {
      double& wT = ok ? worst_T : worst_T_refused;
      double& wR = ok ? worst_rot : worst_rot_refused;
      wT = std::max(wT, std::fabs(dT(i)) / std::sqrt(r.covariance(i, i)));
      wR = std::max(wR, std::fabs(drot(i)) / std::sqrt(r.covariance(3 + i, 3 + i)));
    }
    ++compared;
    if (ok) ++passed;
  }
  std::printf("%d step-4 segments compared (%d passed the gate): worst |fit - Ceres| = %.3f / %.3f sigma (T_c / "
              "rotation), refused ones %.3f / %.3f\n",
              compared, passed, worst_T, worst_rot, worst_T_refused, worst_rot_refused);
  EXPECT_GE(compared, 30);
  EXPECT_GE(passed, 5);
  // Measured over 15 runs of 40 segments: at most 0.001 sigma (T_c and
  // rotation) where the fit passed its gate (13-17 per run), 0.003 where the
  // rms gate refused it (outliers); before the fit's prior was put on C_c's
  // rotation vector as here (it was on the sum of the increments): 0.051
  // and 0.189 sigma.
  EXPECT_LT(worst_T, 0.15);
  EXPECT_LT(worst_rot, 0.15);
  EXPECT_LT(worst_T_refused, 0.3);
  EXPECT_LT(worst_rot_refused, 0.4);
}

}  // namespace
}  // namespace magstride
