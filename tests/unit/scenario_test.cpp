#include <gtest/gtest.h>

#include "tools/sim/gait.h"

namespace magstride::sim {
namespace {

TEST(Scenario, ParsesCommandsAndComments) {
  Scenario s;
  std::string err;
  ASSERT_TRUE(parse_scenario_text("name t\nspeed 1.2 # m/s\nstand 2\nwalk 10\nturn -90 2\nstairs up 3 0.17 0.28\n",
                                  "t.scn", s, err)) << err;
  EXPECT_EQ(s.name, "t");
  ASSERT_EQ(s.route.size(), 4u);
  EXPECT_EQ(s.route[1].kind, RoutePrimitive::kLine);
  EXPECT_DOUBLE_EQ(s.route[1].speed_mps, 1.2);
  EXPECT_LT(s.route[2].curvature_1pm, 0.0);
  EXPECT_NEAR(s.route[3].length_m, 0.84, 1e-12);
}

TEST(Scenario, ErrorsNameTheLine) {
  Scenario s;
  std::string err;
  EXPECT_FALSE(parse_scenario_text("walk 10\njump 3\n", "x.scn", s, err));
  EXPECT_NE(err.find("x.scn:2:"), std::string::npos) << err;
  EXPECT_FALSE(parse_scenario_text("walk ten\n", "x.scn", s, err));
  EXPECT_NE(err.find("x.scn:1:"), std::string::npos) << err;
  EXPECT_FALSE(parse_scenario_text("stairs sideways 3 0.1 0.3\n", "x.scn", s, err));
  EXPECT_FALSE(parse_scenario_text("# nothing\n", "x.scn", s, err));
  EXPECT_FALSE(parse_scenario("/nonexistent.scn", s, err));
}

TEST(GaitPlan, FeetAlternateAndEndTogether) {
  Scenario s;
  std::string err;
  ASSERT_TRUE(parse_scenario_text("stand 2\nwalk 20\nstand 1\n", "t", s, err));
  GaitPlan plan(s, GaitParams(), 0.0, Rng(3));
  ASSERT_FALSE(plan.motions(0).empty());
  ASSERT_FALSE(plan.motions(1).empty());
  EXPECT_LT(plan.motions(1).front().t_start_s, plan.motions(0).front().t_start_s);  // right leads
  const Eigen::Vector3d l = plan.motions(0).back().heel_to_m, r = plan.motions(1).back().heel_to_m;
  EXPECT_NEAR(0.5 * (l.x() + r.x()), 20.0, 0.05);
  EXPECT_NEAR((l - r).norm(), GaitParams().lateral_spacing_m, 0.01);
  // Velocity is the derivative of position (jets), checked by finite differences.
  const Eigen::Vector3d r_imu(0.12, 0, 0.07);
  const auto& m = plan.motions(0)[3];
  const double t = m.t_start_s + 0.4 * m.duration_s, h = 1e-5;
  const FootPose a = plan.pose(0, t - h, r_imu, Eigen::Matrix3d::Identity());
  const FootPose c = plan.pose(0, t + h, r_imu, Eigen::Matrix3d::Identity());
  const FootPose b = plan.pose(0, t, r_imu, Eigen::Matrix3d::Identity());
  EXPECT_LT(((c.pos_m - a.pos_m) / (2 * h) - b.vel_mps).norm(), 1e-6);
  EXPECT_LT(((c.vel_mps - a.vel_mps) / (2 * h) - b.accel_mps2).norm(), 1e-4);
}

}  // namespace
}  // namespace magstride::sim
