// Two-foot gait: a scenario (route commands) becomes a centre line, the centre
// line becomes footprints and step timings, and each foot's trajectory between
// footprints is a smooth analytic function of time evaluated with Jet2.
//
// Foot frame: x forward (heel to toe), y left, z up; origin at the heel. One
// foot motion (heel-off to foot-flat) is parametrised by tau in [0, 1]:
//   pitch  theta(tau): toe-down lobe peaking near tau=0.25 (heel-off, toe-off),
//                      toe-up lobe peaking near tau=0.85 (heel strike), zero
//                      with zero rate and acceleration at both ends;
//   contact point X(tau): from the toe's start position to the heel's end
//                      position with a septic smoothstep (so it barely moves
//                      while the foot rolls over the toe early and the heel
//                      late), plus a clearance bump in z;
//   the foot rotates about a point that slides from toe (early) to heel (late).
// IMU position = X + R (r_imu - r_ref(tau)). Everything is C2 at the ends of a
// motion, so the truth acceleration is continuous and exactly zero at rest.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "tools/sim/jet.h"
#include "tools/sim/random.h"

namespace magstride::sim {

struct RoutePrimitive {
  enum Kind { kLine, kArc, kStairs, kStand } kind = kLine;
  double length_m = 0.0;      // along the centre line (0 for stand)
  double curvature_1pm = 0.0; // arc: +left
  double speed_mps = 1.3;
  int stair_count = 0;
  double stair_rise_m = 0.0;  // signed: + up
  double stair_run_m = 0.0;
  double stand_s = 0.0;
  int source_line = 0;
};

struct Scenario {
  std::string name;
  double rate_hz = 400.0;
  std::vector<RoutePrimitive> route;
};

// Parses a scenario file; on error returns false and sets `error` to
// "FILE:LINE: message".
bool parse_scenario(const std::string& path, Scenario& out, std::string& error);
bool parse_scenario_text(const std::string& text, const std::string& origin, Scenario& out,
                         std::string& error);

struct GaitParams {
  double lateral_spacing_m = 0.20;  // heel-to-heel across the walking direction
  double foot_length_m = 0.26;
  double clearance_m = 0.06;        // extra lift of the contact point mid-swing
  double toe_off_pitch_rad = 0.70;  // peak toe-down pitch (heel raised)
  double heel_strike_pitch_rad = 0.35;
  double roll_rad = 0.05;
  // Terminal stance (Perry's forefoot rocker): the heel starts to rise about
  // the toe while the foot still bears weight, slowly, before the push-off
  // proper. A zero-velocity detector calls much of it still, so the sensor's
  // rise there is lost to the ZUPTs (see docs/simulator.md).
  double heel_rise_pitch_rad = 0.10;  // pitch reached when the motion starts (5.7 deg)
  double heel_rise_s = 0.15;          // how long before the motion it begins
  // The heel rise may hand its rate on to the push-off: it then ends turning
  // at heel_rise_exit_factor x its mean rate (0.10 / 0.15 s: 1.3 rad/s with
  // 2), and the motion starts at that rate. With 0 (the default) the foot
  // stops an instant between heel rise and toe-off, which a real foot does
  // not: a detector finds a 40 ms "stance" there after 12 of 54 stances of
  // straight59 seed 48, on the OpenShoe loops after 1 of 50. Measured and
  // left off by default (docs/simulator.md, "Heel rise to toe-off").
  double heel_rise_exit_factor = 0.0;
  // Mid-stance roll. Real feet that a detector holds still are not still:
  // on the OpenShoe loops they pitch toe-down by a median 0.043 rad over the
  // held part of each stance, at 0.13-0.16 rad/s throughout it
  // (tools/compare-sim-real, docs/simulator.md). A rigid foot bearing weight
  // can only turn about where it bears it, the centre of pressure, which
  // travels from the heel to the forefoot through stance (Perry's heel,
  // ankle and forefoot rockers; J. Perry, J. Burnfield, Gait Analysis, 2nd
  // ed., 2010, ch. 4). So the foot turns toe-down by stance_roll_rad over
  // the rest before each motion (its last stance_roll_max_s at most), about
  // a contact that travels from the heel, where the landing leaves it (the
  // motion ends turning about the heel: the same point keeps the velocity
  // continuous), to the forefoot, which it reaches when the heel rise
  // begins. The sole's curvature that would make this an exact roll (a few
  // millimetres) is not modelled. 0 turns it off: a stance that is still
  // until the heel rise.
  double stance_roll_rad = 0.043;
  double stance_roll_max_s = 0.5;
  double motion_fraction = 1.12;    // foot motion time / step period
  double stair_step_period_s = 0.62;
  double step_jitter = 0.03;        // relative, per step (length and time)
  double start_still_s = 0.0;       // added before the route's first command
};

struct FootMotion {
  double t_start_s, duration_s;
  Eigen::Vector3d heel_from_m, heel_to_m;
  double yaw_from_rad, yaw_to_rad;
  double clearance_m, toe_off_pitch_rad, heel_strike_pitch_rad, roll_rad;
  double heel_rise_pitch_rad = 0.0;  // reached at t_start_s (GaitParams)
  double heel_rise_exit_rate_radps = 0.0;  // the rate it ends and the motion starts with
  double stance_roll_rad = 0.0;      // the mid-stance roll before this motion (GaitParams)
  // Where the rest before this motion is no longer than stance_roll_max_s,
  // the roll spans all of it and the previous motion lands already rolling
  // at this rate (the roll's mean), so that the foot never stops between
  // landing and heel rise, as real feet do not (docs/simulator.md).
  double roll_entry_rate_radps = 0.0;
  double landing_exit_rate_radps = 0.0;  // the next motion's roll_entry_rate
};

struct FootPose {
  Eigen::Vector3d pos_m, vel_mps, accel_mps2;  // of the IMU (or any point)
  Eigen::Matrix3d R_world_from_body;
  Eigen::Vector3d omega_b_radps;
  // In stance: on the ground at rest, the mid-stance roll included (not
  // exactly still then: the roll is what a ZUPT gets wrong), the heel rise
  // and the motion excluded.
  bool still = true;
  double heel_strike_time_s = -1.0;  // of the motion in progress or just ended
};

class GaitPlan {
 public:
  // Builds footprints and timings for both feet (0 left, 1 right).
  GaitPlan(const Scenario& scenario, const GaitParams& params, double initial_heading_rad,
           Rng rng);

  double duration_s() const { return duration_s_; }
  double route_length_m() const { return route_length_m_; }
  const std::vector<FootMotion>& motions(int foot) const { return motions_[foot]; }
  Eigen::Vector3d rest_heel(int foot) const { return initial_heel_[foot]; }
  double rest_yaw(int foot) const { return initial_yaw_[foot]; }

  // Pose of a point fixed on the foot (r_point_foot, in the foot frame) whose
  // body axes are the foot axes rotated by R_foot_from_body.
  FootPose pose(int foot, double t_s, const Eigen::Vector3d& r_point_foot,
                const Eigen::Matrix3d& R_foot_from_body) const;
  // Index of the motion in progress at t (or -1); cursors make sequential
  // queries O(1).
  int motion_index(int foot, double t_s) const;

  const GaitParams& params() const { return params_; }

 private:
  // Between motions (the mid-stance roll and the heel rise included) and
  // during motion m.
  FootPose pose_at_rest(int foot, double t_s, const Eigen::Vector3d& r_point_foot,
                        const Eigen::Matrix3d& R_foot_from_body) const;
  FootPose pose_in_motion(const FootMotion& m, double t_s, const Eigen::Vector3d& r_point_foot,
                          const Eigen::Matrix3d& R_foot_from_body) const;

  GaitParams params_;
  std::array<std::vector<FootMotion>, 2> motions_;
  std::array<Eigen::Vector3d, 2> initial_heel_;
  std::array<double, 2> initial_yaw_{};
  double duration_s_ = 0.0;
  double route_length_m_ = 0.0;
  mutable std::array<size_t, 2> cursor_{0, 0};
};

}  // namespace magstride::sim
