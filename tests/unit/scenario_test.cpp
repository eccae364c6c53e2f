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

TEST(Scenario, ParsesTheFirefighterMotions) {
  Scenario s;
  std::string err;
  ASSERT_TRUE(parse_scenario_text("run 30\nrun 20 3.5\ncrawl 8\nladder up 10 0.30\nladder down 4 0.25\nkneel 5\n",
                                  "t.scn", s, err)) << err;
  ASSERT_EQ(s.route.size(), 6u);
  EXPECT_EQ(s.route[0].kind, RoutePrimitive::kRun);
  EXPECT_DOUBLE_EQ(s.route[0].length_m, 30.0);
  EXPECT_DOUBLE_EQ(s.route[0].run_speed_mps, 0.0);  // drawn per walk
  EXPECT_DOUBLE_EQ(s.route[1].run_speed_mps, 3.5);
  EXPECT_EQ(s.route[2].kind, RoutePrimitive::kCrawl);
  EXPECT_EQ(s.route[3].kind, RoutePrimitive::kLadder);
  EXPECT_EQ(s.route[3].rung_count, 10);
  EXPECT_DOUBLE_EQ(s.route[3].rung_rise_m, 0.30);
  EXPECT_DOUBLE_EQ(s.route[4].rung_rise_m, -0.25);
  EXPECT_EQ(s.route[5].kind, RoutePrimitive::kKneel);
  EXPECT_DOUBLE_EQ(s.route[5].stand_s, 5.0);
  const int codes[] = {kMotionRun, kMotionRun, kMotionCrawl, kMotionLadderUp, kMotionLadderDown, kMotionKneel};
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(motion_code(s.route[i]), codes[i]) << i;
  EXPECT_STREQ(motion_name(kMotionLadderDown), "ladder_down");
  EXPECT_STREQ(motion_name(kMotionStand), "stand");
}

TEST(Scenario, BadFirefighterMotionsNameTheLine) {
  const char* const bad[] = {
      "run 0",   "run -3",     "run 10 2.0",  "run 10 4.5",           "run",          "run 10 3 1",
      "crawl",   "crawl 0.2",  "crawl 5 1",   "crawl far",            "ladder 10 0.3", "ladder sideways 10 0.3",
      "ladder up 1 0.3", "ladder up 2.5 0.3", "ladder up 10 0.2", "ladder down 10 0.4", "ladder up 61 0.3",
      "ladder up 10", "kneel",   "kneel -1",   "kneel 601",   "kneel 2 3"};
  for (const char* line : bad) {
    Scenario s;
    std::string err;
    EXPECT_FALSE(parse_scenario_text(std::string("walk 3\n") + line + "\n", "f.scn", s, err)) << line;
    EXPECT_NE(err.find("f.scn:2:"), std::string::npos) << line << ": " << err;
  }
}

// Each motion from a stand: both feet end together on their soles, the
// ladder's floor is reached, the codes follow the route, and velocity and
// acceleration are the derivatives of the pose throughout (jets, checked by
// finite differences inside the motions and the dragging rests).
TEST(GaitPlan, FirefighterMotionsEndTogetherAndAreSmooth) {
  Scenario s;
  std::string err;
  ASSERT_TRUE(parse_scenario_text("stand 2\nwalk 3\ncrawl 3\nkneel 2\nladder up 6 0.3\nwalk 2\nladder down 6 0.3\n"
                                  "run 12\nwalk 2\nstand 1\n",
                                  "t", s, err)) << err;
  GaitParams params;
  GaitPlan plan(s, params, 0.3, Rng(3), Rng(4));
  for (int f = 0; f < 2; ++f) ASSERT_GT(plan.motions(f).size(), 25u);
  const Eigen::Vector3d l = plan.motions(0).back().heel_to_m, r = plan.motions(1).back().heel_to_m;
  EXPECT_NEAR((l - r).norm(), params.lateral_spacing_m, 0.01);
  EXPECT_NEAR(l.z(), 0.0, 1e-9);  // up 6 rungs and down 6
  EXPECT_NEAR(0.5 * (l + r).head<2>().norm(), plan.route_length_m(), 0.1);
  std::vector<int> seen;
  for (double t = 0.0; t < plan.duration_s(); t += 0.01)
    if (seen.empty() || seen.back() != plan.motion_code(t)) seen.push_back(plan.motion_code(t));
  const std::vector<int> expected = {kMotionStand, kMotionWalk,   kMotionCrawl,      kMotionKneel,
                                     kMotionLadderUp, kMotionWalk, kMotionLadderDown, kMotionRun,
                                     kMotionWalk,  kMotionStand};
  EXPECT_EQ(seen, expected);
  double z_top = -1.0, worst_v = 0.0, worst_a = 0.0;
  const Eigen::Vector3d r_imu(0.12, 0, 0.07);
  const double h = 1e-5;
  for (int f = 0; f < 2; ++f)
    for (double t = 0.0; t < plan.duration_s(); t += 0.0137) {
      const FootPose a = plan.pose(f, t - h, r_imu, Eigen::Matrix3d::Identity());
      const FootPose c = plan.pose(f, t + h, r_imu, Eigen::Matrix3d::Identity());
      const FootPose b = plan.pose(f, t, r_imu, Eigen::Matrix3d::Identity());
      worst_v = std::max(worst_v, ((c.pos_m - a.pos_m) / (2 * h) - b.vel_mps).norm());
      worst_a = std::max(worst_a, ((c.vel_mps - a.vel_mps) / (2 * h) - b.accel_mps2).norm());
      z_top = std::max(z_top, b.pos_m.z());
    }
  EXPECT_GT(z_top, 6 * 0.3);
  // A step's edges (a sample straddling a motion's start or end) are C2, not
  // smoother: the differences' own error there stays well below these.
  EXPECT_LT(worst_v, 1e-4);
  EXPECT_LT(worst_a, 0.05);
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
