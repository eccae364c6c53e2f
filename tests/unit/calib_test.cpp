// calib/: bench reader, CGAL triangulation, Ceres fits, the blob export, and
// the model selection on a simulated bench session.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <random>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "calib/bench_data.h"
#include "calib/dipole_fit.h"
#include "calib/export.h"
#include "calib/field_triangulation.h"
#include "calib/model_selection.h"
#include "common/field/tabulated_field.h"
#include "tools/sim/magnetics.h"

namespace magstride::calib {
namespace {

std::vector<Eigen::Vector3d> shell_points(std::mt19937_64& rng, int n, double lo, double hi) {
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(0, 1);
  std::vector<Eigen::Vector3d> p;
  for (int i = 0; i < n; ++i)
    p.push_back(Eigen::Vector3d(nd(rng), nd(rng), nd(rng)).normalized() * (lo * std::pow(hi / lo, ud(rng))));
  return p;
}

const auto kNoFallback = [](const Eigen::Vector3d&) { return Eigen::Vector3d::Constant(-999.0).eval(); };

// Barycentric interpolation is exact for a linear field: any error is in the
// point location or the weights.
TEST(FieldTriangulation, InterpolatesALinearFieldExactly) {
  std::mt19937_64 rng(21);
  const auto pts = shell_points(rng, 2000, 0.05, 0.6);
  Eigen::Matrix3d G = Eigen::Matrix3d::Random() * 100;
  const Eigen::Vector3d c = Eigen::Vector3d::Random();
  std::vector<Eigen::Vector3d> v;
  for (const auto& p : pts) v.push_back(G * p + c);
  for (int scaled = 0; scaled < 2; ++scaled) {
    std::vector<Eigen::Vector3d> vals = v;
    if (scaled)  // the r^3 mode interpolates |p|^3 B: feed it B = (G p + c)/|p|^3
      for (size_t i = 0; i < pts.size(); ++i) vals[i] = v[i] / std::pow(pts[i].norm(), 3);
    FieldTriangulation tri;
    std::string err;
    ASSERT_TRUE(tri.build(pts, vals, scaled == 1, err)) << err;
    const auto q = shell_points(rng, 3000, 0.15, 0.4);
    const auto batch = tri.interpolate_batch(q, kNoFallback);
    for (size_t i = 0; i < q.size(); ++i) {
      const auto one = tri.interpolate(q[i], kNoFallback);
      ASSERT_TRUE(one.inside && batch[i].inside);
      Eigen::Vector3d expect = G * q[i] + c;
      if (scaled) expect /= std::pow(q[i].norm(), 3);
      EXPECT_LT((one.value - expect).norm(), 1e-9 * expect.norm());
      EXPECT_LT((batch[i].value - one.value).norm(), 1e-9 * expect.norm());
    }
  }
}

TEST(FieldTriangulation, OutsideTheHullTheFallbackAnswersAndSaysSo) {
  std::mt19937_64 rng(22);
  const auto pts = shell_points(rng, 500, 0.1, 0.3);
  FieldTriangulation tri;
  std::string err;
  ASSERT_TRUE(tri.build(pts, pts, false, err));
  const auto r = tri.interpolate(Eigen::Vector3d(0.5, 0, 0), kNoFallback);
  EXPECT_FALSE(r.inside);
  EXPECT_EQ(r.value.x(), -999.0);
}

TEST(FieldTriangulation, RejectsDegenerateInput) {
  std::string err;
  FieldTriangulation tri;
  std::vector<Eigen::Vector3d> three = {{0, 0, 0.1}, {0.1, 0, 0}, {0, 0.1, 0}};
  EXPECT_FALSE(tri.build(three, three, false, err));
  EXPECT_NE(err.find("at least 4"), std::string::npos) << err;
  std::vector<Eigen::Vector3d> plane;
  for (int i = 0; i < 50; ++i) plane.emplace_back(0.1 + 0.01 * i, 0.05 * std::sin(i), 0.2);
  EXPECT_FALSE(tri.build(plane, plane, false, err));
  EXPECT_NE(err.find("coplanar"), std::string::npos) << err;
  std::mt19937_64 rng(23);
  auto dup = shell_points(rng, 100, 0.1, 0.3);
  dup.push_back(dup[10]);
  EXPECT_FALSE(tri.build(dup, dup, false, err));
  EXPECT_NE(err.find("duplicate"), std::string::npos) << err;
}

// Synthetic readings from the fitted model's own form: the fit must recover
// the truth within its reported uncertainty (seeded, several draws).
TEST(DipoleFit, RecoversAPointDipoleWithinItsUncertainty) {
  for (uint64_t seed : {31u, 32u, 33u}) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> nd;
    MagnetModel truth;
    truth.dipoles.push_back({Eigen::Vector3d(0.05 * nd(rng), 0.05 * nd(rng), 3.3), 1e-3 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng))});
    truth.offset_uT = 30.0 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
    for (double& e : truth.soft_iron) e = 0.01 * nd(rng);
    FitOptions fo;
    fo.sigma_pos_m = 0.0;
    std::vector<BenchPoint> pts;
    for (const auto& p : shell_points(rng, 1500, 0.08, 0.5)) {
      BenchPoint b;
      b.pos_m = p;
      b.samples = 16;
      b.field_uT = truth.reading_uT(p, Eigen::Matrix3d::Identity()) +
                   fo.sigma_noise_uT / 4.0 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
      pts.push_back(b);
    }
    const FitResult r = fit_magnet(pts, fo);
    ASSERT_TRUE(r.ok) << r.message;
    ASSERT_TRUE(r.covariance_ok);
    EXPECT_NEAR(r.chi2_per_dof, 1.0, 0.15);
    std::vector<double> t, e;
    for (int i = 0; i < 3; ++i) t.push_back(truth.dipoles[0].moment_Am2(i)), e.push_back(r.model.dipoles[0].moment_Am2(i));
    for (int i = 0; i < 3; ++i) t.push_back(truth.dipoles[0].centre_m(i)), e.push_back(r.model.dipoles[0].centre_m(i));
    for (int i = 0; i < 3; ++i) t.push_back(truth.offset_uT(i)), e.push_back(r.model.offset_uT(i));
    for (double x : truth.soft_iron) t.push_back(x);
    for (double x : r.model.soft_iron) e.push_back(x);
    ASSERT_EQ(r.parameter_sigma.size(), t.size());
    for (size_t i = 0; i < t.size(); ++i)
      EXPECT_LT(std::fabs(e[i] - t[i]), 4.5 * r.parameter_sigma[i]) << r.parameter_names[i] << " seed " << seed;
  }
}

TEST(DipoleFit, RefusesTooFewPoints) {
  std::vector<BenchPoint> pts(4);
  for (size_t i = 0; i < pts.size(); ++i) pts[i].pos_m = Eigen::Vector3d(0.1 * (i + 1), 0.05, 0.02);
  FitOptions fo;
  fo.dipoles = 3;
  EXPECT_FALSE(fit_magnet(pts, fo).ok);
}

// A simulated bench session with the finite magnet (the simulator's truth).
std::vector<BenchPoint> finite_magnet_session(uint64_t seed, int n, std::vector<Eigen::Vector3d>* truth) {
  sim::CylinderMagnet magnet;
  magnet.build();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd;
  const Eigen::Vector3d offset(20, -30, 10);
  std::vector<BenchPoint> pts;
  for (const auto& p : shell_points(rng, n, 0.08, 0.6)) {
    BenchPoint b;
    b.pos_m = p;
    b.samples = 256;
    const Eigen::Vector3d clean = magnet.field_uT(p) + offset;
    b.field_uT = clean + 0.61 / 16.0 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
    if (truth) truth->push_back(clean);
    pts.push_back(b);
  }
  return pts;
}

// What the MCU looks up equals, at every grid node inside the bench hull, the
// dipoles plus the host's CGAL interpolation of the residual there, to float
// precision; between nodes it is the trilinear resample (FloatLookupMatches-
// DoubleToFloatTolerance covers float against double there).
TEST(Export, TargetLookupMatchesTheHostsCgalInterpolationAtTheNodes) {
  const auto pts = finite_magnet_session(41, 2500, nullptr);
  FitOptions fo;
  const FitResult r = fit_magnet(pts, fo);
  ASSERT_TRUE(r.ok);
  auto cal = std::make_unique<FieldCalibration>();
  ExportStats st;
  std::string err;
  GridSpec grid;
  ASSERT_TRUE(make_calibration(pts, r.model, grid, 7, *cal, st, err)) << err;
  EXPECT_GT(st.nodes_outside_hull, 0u);  // the shells' ends: r_min 5 cm < 8 cm scan start
  // The host side, independently: residuals at the bench points, CGAL.
  FieldCalibration dip = *cal;
  dip.n_r = dip.n_theta = dip.n_phi = 0;
  TabulatedField<double> dipoles(&dip);
  std::vector<Eigen::Vector3d> pos, res;
  const auto bm = magnet_frame_fields(pts, r.model);
  for (size_t i = 0; i < pts.size(); ++i) {
    pos.push_back(pts[i].pos_m);
    res.push_back(bm[i] - dipoles.evaluate(pts[i].pos_m).field_uT);
  }
  FieldTriangulation tri;
  ASSERT_TRUE(tri.build(pos, res, true, err));
  TabulatedField<float> target(cal.get());
  int compared = 0;
  for (int ir = 0; ir < cal->n_r; ++ir)
    for (int it = 0; it < cal->n_theta; ++it)
      for (int ip = 0; ip < cal->n_phi; ++ip) {
        Eigen::Vector3d p = TabulatedField<double>::node_position(*cal, ir, it, ip);
        p *= ir == 0 ? 1 + 1e-6 : (ir + 1 == cal->n_r ? 1 - 1e-6 : 1.0);
        const auto host = tri.interpolate(p, kNoFallback);
        if (!host.inside) continue;
        const Eigen::Vector3d expect = dipoles.evaluate(p).field_uT + host.value;
        const auto got = target.evaluate(p.cast<float>());
        ASSERT_TRUE(got.valid && got.tabulated);
        EXPECT_LT((got.field_uT.cast<double>() - expect).norm(), 2e-5 * expect.norm()) << p.transpose();
        ++compared;
      }
  EXPECT_GT(compared, 3000);
}

// The done criterion, on a seeded simulated session: the best model's
// cross-validated error between 10 and 40 cm is at most 1% of |B|, and the
// multi-dipole beats the point dipole against the truth (the finite magnet's
// octupole is real).
TEST(ModelSelection, BestModelWithinOnePercentBetween10And40cm) {
  std::vector<Eigen::Vector3d> truth;
  const auto pts = finite_magnet_session(51, 1500, &truth);
  SelectionOptions so;
  so.fit.soft_iron = false;
  so.dipole_counts = {1, 3};
  so.truth = &truth;
  const SelectionResult r = cross_validate(pts, so, nullptr);
  ASSERT_FALSE(r.best.empty());
  double best = 1e9, d1 = -1, d3 = -1, tri = -1;
  for (const auto& m : r.models) {
    best = std::min(best, m.rms_rel_pct_10_40);
    if (m.model == "dipole1") d1 = m.truth_rms_rel_pct_10_40;
    if (m.model == "dipole3") d3 = m.truth_rms_rel_pct_10_40;
    if (m.model == "tri") tri = m.rms_rel_pct_10_40;
  }
  EXPECT_LE(best, 1.0);
  EXPECT_LT(d3, d1);
  EXPECT_GT(tri, best);  // 1500 points are far too sparse for linear interpolation
}

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}

std::string bench_text(int rows, const std::string& extra_row = "", int insert_at = -1) {
  std::string s = "x_m,y_m,z_m,bx_uT,by_uT,bz_uT\n";
  std::mt19937_64 rng(61);
  for (const auto& p : shell_points(rng, rows, 0.1, 0.4)) {
    if (insert_at-- == 0) s += extra_row + "\n";
    char buf[200];
    std::snprintf(buf, sizeof buf, "%.6f,%.6f,%.6f,1,2,3\n", p.x(), p.y(), p.z());
    s += buf;
  }
  return s;
}

TEST(BenchCsv, BadInputNamesTheLine) {
  BenchReadOptions opt;
  BenchSession s;
  std::string err;
  ASSERT_TRUE(read_bench_csv(write_file("ok.csv", bench_text(30)), opt, s, err)) << err;
  EXPECT_EQ(s.points.size(), 30u);
  // Line 1 is the header; the inserted row becomes line 6.
  EXPECT_FALSE(read_bench_csv(write_file("m.csv", bench_text(30, "0.1,0.2,abc,1,2,3", 4)), opt, s, err));
  EXPECT_NE(err.find(":6:"), std::string::npos) << err;
  EXPECT_FALSE(read_bench_csv(write_file("n.csv", bench_text(30, "0.1,0.2,0.3,nan,2,3", 4)), opt, s, err));
  EXPECT_NE(err.find(":6: NaN"), std::string::npos) << err;
  EXPECT_FALSE(read_bench_csv(write_file("f.csv", bench_text(30, "0.1,0.2,0.3,1,2", 4)), opt, s, err));
  EXPECT_NE(err.find(":6:"), std::string::npos) << err;
  EXPECT_FALSE(read_bench_csv(write_file("d.csv", bench_text(30, "0.1,0.2,0.3,1,2,3", 4) + "0.1,0.2,0.3,5,5,5\n"), opt, s, err));
  EXPECT_NE(err.find("duplicate"), std::string::npos) << err;
  EXPECT_NE(err.find("line 6"), std::string::npos) << err;
  EXPECT_FALSE(read_bench_csv(write_file("c.csv", bench_text(30, "0.001,0,0,1,2,3", 4)), opt, s, err));
  EXPECT_NE(err.find(":6:"), std::string::npos) << err;
  EXPECT_FALSE(read_bench_csv(write_file("few.csv", bench_text(10)), opt, s, err));
  EXPECT_NE(err.find("at least 20"), std::string::npos) << err;
  EXPECT_FALSE(read_bench_csv(write_file("col.csv", "x_m,y_m,z_m,bx_uT,by_uT\n0.1,0.1,0.1,1,1\n"), opt, s, err));
  EXPECT_NE(err.find("missing column 'bz_uT'"), std::string::npos) << err;
  // Saturated rows are counted, not fitted.
  ASSERT_TRUE(read_bench_csv(write_file("sat.csv", bench_text(30, "0.1,0.2,0.3,1600,2,3", 4)), opt, s, err)) << err;
  EXPECT_EQ(s.saturated_rows, 1u);
  EXPECT_EQ(s.points.size(), 30u);
}

// A rotation vector the reader accepts (finite) is a rotation, however
// large: 1e160 rad squared overflowed to an infinite angle and a NaN matrix
// (the bench fuzzer's regress-huge-rotation).
TEST(BenchCsv, RigRotationOfAHugeRotationVectorIsARotation) {
  BenchPoint p;
  p.rotvec_rad = Eigen::Vector3d(0, 1e160, 0);
  const Eigen::Matrix3d R = rig_rotation(p);
  ASSERT_TRUE(R.allFinite());
  EXPECT_TRUE((R * R.transpose()).isIdentity(1e-12));
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_NEAR((R * Eigen::Vector3d::UnitY() - Eigen::Vector3d::UnitY()).norm(), 0.0, 1e-12);  // about y
}

}  // namespace
}  // namespace magstride::calib
