// The trigonometry common/ does itself (eigen.h) so that the MCU image and
// the host builds round alike: it must also be right.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "common/eigen.h"

namespace magstride {
namespace {

TEST(DeterministicMath, SeriesMatchLibmInTheirRange) {
  for (int i = -800; i <= 800; ++i) {
    const double h = 0.001 * i;
    double s, c;
    sin_cos_series(h, s, c);
    EXPECT_NEAR(s, std::sin(h), 1e-15);
    EXPECT_NEAR(c, std::cos(h), 1e-15);
  }
  std::mt19937_64 rng(3);
  std::normal_distribution<double> nd;
  for (int i = 0; i < 100000; ++i) {
    const double y = nd(rng), x = nd(rng);
    ASSERT_NEAR(atan2_det(y, x), std::atan2(y, x), 1e-14) << y << " " << x;
    ASSERT_NEAR(atan2_det(float(y), float(x)), std::atan2(double(float(y)), double(float(x))), 5e-7);
  }
  EXPECT_EQ(atan2_det(0.0, 0.0), 0.0);
  EXPECT_NEAR(atan2_det(0.0, -1.0), M_PI, 1e-15);
  EXPECT_NEAR(atan2_det(-1.0, 0.0), -M_PI / 2, 1e-15);
}

TEST(DeterministicMath, Log2AndExp2MatchLibm) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> decades(-30, 30);
  for (int i = 0; i < 100000; ++i) {
    const double x = std::pow(10.0, decades(rng));
    ASSERT_NEAR(log2_det(x), std::log2(x), 1e-10) << x;
    ASSERT_NEAR(log2_det(float(x)), std::log2(double(float(x))), 2e-5) << x;
    const double y = decades(rng);
    ASSERT_NEAR(exp2_det(y) / std::exp2(y), 1.0, 1e-13) << y;
    ASSERT_NEAR(double(exp2_det(float(y))) / std::exp2(double(float(y))), 1.0, 2e-6) << y;
  }
  EXPECT_EQ(log2_det(1.0), 0.0);
  EXPECT_EQ(log2_det(0.5f), -1.0f);
  EXPECT_EQ(exp2_det(3.0), 8.0);
  EXPECT_EQ(exp2_det(-2.0f), 0.25f);
}

TEST(DeterministicMath, RotationVectorRoundTripsAndYawQuatTurns) {
  std::mt19937_64 rng(4);
  std::normal_distribution<double> nd;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d rv = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)) * (i % 2 ? 0.05 : 1.0);
    const Eigen::Quaterniond q = quat_from_rotvec(rv);
    const Eigen::AngleAxisd ref(rv.norm(), rv.normalized());
    EXPECT_LT((q.toRotationMatrix() - ref.toRotationMatrix()).norm(), 1e-14);
    if (rv.norm() < 3.0) {
      EXPECT_LT((rotvec_from_quat(q) - rv).norm(), 1e-13);
    }
    const double a = std::atan2(nd(rng), nd(rng)), b = std::atan2(nd(rng), nd(rng));
    const Eigen::Quaterniond y = yaw_quat_between(std::cos(a), std::sin(a), std::cos(b), std::sin(b));
    const Eigen::Vector3d turned = y * Eigen::Vector3d(std::cos(a), std::sin(a), 0);
    // Half-angle square roots lose digits near a half turn (1 + c ~ 0).
    EXPECT_LT((turned - Eigen::Vector3d(std::cos(b), std::sin(b), 0)).norm(), 1e-7);
  }
}

}  // namespace
}  // namespace magstride
