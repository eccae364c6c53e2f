// Field models: analytic derivatives against central differences, near the
// dipole's axis, its equator and its minimum range; the point dipole against
// the simulator's finite cylinder (the estimator's model error).
#include <gtest/gtest.h>

#include "common/field/dipole_field.h"
#include "tools/sim/magnetics.h"
#include "tools/sim/random.h"

namespace magstride {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

Matrix3d numeric_jacobian(const DipoleField<double>& f, const Vector3d& r) {
  Matrix3d J;
  const double h = 1e-7 * std::max(1.0, r.norm());
  for (int j = 0; j < 3; ++j) {
    Vector3d dp = r, dm = r;
    dp(j) += h;
    dm(j) -= h;
    J.col(j) = (f.evaluate(dp).field_uT - f.evaluate(dm).field_uT) / (2 * h);
  }
  return J;
}

TEST(DipoleField, MatchesTheTextbookOnAxisAndEquator) {
  const DipoleField<double> f(Vector3d(0, 0, 2.0), Vector3d::Zero());
  // On axis: B = 2 k m / d^3; on the equator: B = -k m / d^3.
  EXPECT_NEAR(f.evaluate(Vector3d(0, 0, 0.2)).field_uT.z(), 2 * 0.1 * 2.0 / 0.008, 1e-9);
  EXPECT_NEAR(f.evaluate(Vector3d(0.2, 0, 0)).field_uT.z(), -0.1 * 2.0 / 0.008, 1e-9);
  EXPECT_FALSE(f.evaluate(Vector3d(0, 0, 0.01)).valid);  // inside the minimum range
  EXPECT_FALSE(f.evaluate(Vector3d(NAN, 0, 0.2)).valid);
}

TEST(DipoleField, JacobianMatchesCentralDifferencesIncludingNearSingularDirections) {
  sim::Rng rng(424242);
  const DipoleField<double> f(Vector3d(0.3, -3.1, 0.4), Vector3d(0.001, 0.002, -0.001));
  std::vector<Vector3d> points = {
      Vector3d(0, -0.3, 0) + Vector3d(1e-9, 0, 0),   // on the moment's axis
      Vector3d(0.3, 0.0305, 0.04),                   // near the equatorial plane
      Vector3d(0.0312, 0.002, -0.001),               // just outside the minimum range
  };
  for (int i = 0; i < 200; ++i) {
    Vector3d d(rng.normal(), rng.normal(), rng.normal());
    points.push_back(d.normalized() * rng.uniform(0.04, 0.8));
  }
  for (const auto& r : points) {
    const auto s = f.evaluate(r);
    ASSERT_TRUE(s.valid);
    const Matrix3d Jn = numeric_jacobian(f, r);
    const double scale = std::max(1.0, Jn.norm());
    EXPECT_LT((s.d_field_d_pos - Jn).norm() / scale, 1e-6) << r.transpose();
    EXPECT_LT((s.d_field_d_pos - s.d_field_d_pos.transpose()).norm() / scale, 1e-12);  // curl-free
    EXPECT_NEAR(s.d_field_d_pos.trace() / scale, 0.0, 1e-12);                         // divergence-free
    // d B / d m by differences in the moment.
    Matrix3d Jm;
    for (int j = 0; j < 3; ++j) {
      Vector3d mp = f.moment(), mm = f.moment();
      mp(j) += 1e-6;
      mm(j) -= 1e-6;
      Jm.col(j) = (DipoleField<double>(mp, f.centre()).evaluate(r).field_uT -
                   DipoleField<double>(mm, f.centre()).evaluate(r).field_uT) / 2e-6;
    }
    EXPECT_LT((f.d_field_d_moment(r) - Jm).norm() / std::max(1.0, Jm.norm()), 1e-6);
  }
}

TEST(DipoleField, FloatAgreesWithDouble) {
  const DipoleField<double> fd(Vector3d(0, -3.3, 0), Vector3d::Zero());
  const DipoleField<float> ff(Eigen::Vector3f(0, -3.3f, 0), Eigen::Vector3f::Zero());
  for (double y : {-0.05, -0.15, -0.4, -0.7}) {
    const Vector3d r(0.05, y, 0.02);
    const auto a = fd.evaluate(r);
    const auto b = ff.evaluate(r.cast<float>());
    EXPECT_LT((a.field_uT - b.field_uT.cast<double>()).norm() / a.field_uT.norm(), 1e-5);
    EXPECT_LT((a.d_field_d_pos - b.d_field_d_pos.cast<double>()).norm() / a.d_field_d_pos.norm(), 1e-5);
  }
}

TEST(MultiDipoleField, SumsAndHasFixedCapacity) {
  MultiDipoleField<double> m;
  const DipoleField<double> a(Vector3d(0, 0, 1), Vector3d(0, 0, 0.005));
  const DipoleField<double> b(Vector3d(0, 0, 1), Vector3d(0, 0, -0.005));
  ASSERT_TRUE(m.add(a));
  ASSERT_TRUE(m.add(b));
  const Vector3d r(0.1, 0.05, 0.2);
  const auto s = m.evaluate(r);
  ASSERT_TRUE(s.valid);
  EXPECT_LT((s.field_uT - a.evaluate(r).field_uT - b.evaluate(r).field_uT).norm(), 1e-12);
  for (int i = 2; i < MultiDipoleField<double>::kMaxDipoles; ++i) EXPECT_TRUE(m.add(a));
  EXPECT_FALSE(m.add(a));
}

// The estimator's point dipole against the simulator's finite cylinder (a
// sum of 288 dipoles over its volume): the model error the fit lives with.
// Far away they agree; at 5 cm the finite size shows.
TEST(DipoleField, PointDipoleAgainstFiniteCylinder) {
  sim::CylinderMagnet cyl;
  cyl.build();
  const DipoleField<double> dip(Vector3d(0, 0, cyl.moment_Am2()), Vector3d::Zero());
  auto rel_err = [&](const Vector3d& r) {
    return (dip.evaluate(r).field_uT - cyl.field_uT(r)).norm() / cyl.field_uT(r).norm();
  };
  EXPECT_LT(rel_err(Vector3d(0.3, 0.1, 0.2)), 1e-3);
  EXPECT_LT(rel_err(Vector3d(0, 0, 0.15)), 5e-3);
  EXPECT_GT(rel_err(Vector3d(0, 0, 0.03)), 1e-2);  // the model error is real up close
}

}  // namespace
}  // namespace magstride
