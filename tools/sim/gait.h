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
// The firefighter motions (crawl, ladder, kneel, turning on the spot) are
// posed motions instead: from one FootRest (any posture) to another about a
// fixed point of the foot, C2 as well (docs/simulator.md, "Motions"); a run
// is the walking motion with a run's timing.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "tools/sim/jet.h"
#include "tools/sim/random.h"

namespace magstride::sim {

struct RoutePrimitive {
  enum Kind { kLine, kArc, kStairs, kStand, kRun, kCrawl, kLadder, kKneel } kind = kLine;
  double length_m = 0.0;      // along the centre line (0 for stand and kneel; a ladder's is set per walk)
  double curvature_1pm = 0.0; // arc: +left
  double speed_mps = 1.3;
  int stair_count = 0;
  double stair_rise_m = 0.0;  // signed: + up
  double stair_run_m = 0.0;
  double stand_s = 0.0;       // stand, and kneel's hold
  double run_speed_mps = 0.0; // run: 0 draws it per walk
  int rung_count = 0;         // ladder: rungs climbed, the top (or bottom) floor the last
  double rung_rise_m = 0.0;   // ladder: rung spacing, signed: + up
  int source_line = 0;
};

// The truth column gt_motion: the code of the route command in progress.
// The order is a contract with tools/eval (motion_figures.h) and the
// sidecar's motion_codes.
enum MotionCode {
  kMotionStand = 0, kMotionWalk, kMotionStairsUp, kMotionStairsDown, kMotionRun,
  kMotionCrawl, kMotionLadderUp, kMotionLadderDown, kMotionKneel, kMotionCodeCount
};
const char* motion_name(int code);
int motion_code(const RoutePrimitive& p);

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

// A foot at rest in any posture: on its sole, its toe, a rung or inverted.
// The foot frame's point contact_foot_m sits at contact_world_m, the foot
// turned by Rz(yaw) Ry(pitch) Rx(roll) (pitch + toe-down).
struct FootRest {
  Eigen::Vector3d contact_world_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d contact_foot_m = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0, pitch_rad = 0.0, roll_rad = 0.0;
};

struct FootMotion {
  // kStep: the walking foot motion below (walk, stairs, run). kPose: from
  // one FootRest to another about a fixed point of the foot (crawl, kneel,
  // ladder, turning on the spot), C2 at both ends.
  enum Kind { kStep, kPose } kind = kStep;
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
  double heel_rise_s = 0.0;              // GaitParams::heel_rise_s; shorter in a run's short stance
  double heel_strike_scale = 1.0;        // the heel-strike ring's amplitude factor (runs: harder)
  bool after_run = false;                // the rest before it may be shorter than a walk's heel rise
  // kPose: the rests it goes between (one contact point, to_rest's), a
  // mid-motion offset of the contact (clearance, away from a rung) and of
  // pitch and roll, and the slide of the rest before it: the foot drags
  // from (from_rest - pre_drag) to from_rest while "at rest" (crawling).
  FootRest from_rest, to_rest;
  bool ends_flat = false;  // to_rest on the sole, level: heel_to_m and yaw_to_rad describe it
  Eigen::Vector3d bump_m = Eigen::Vector3d::Zero();
  double pitch_bump_rad = 0.0, roll_bump_rad = 0.0;
  Eigen::Vector3d pre_drag_m = Eigen::Vector3d::Zero();
  double pre_drag_pitch_rad = 0.0;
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
  double heel_strike_scale = 1.0;    // its ring's amplitude factor
};

// The firefighter motions' parameters, drawn once per walk from their own
// stream (GaitPlan's motion_rng), all of them whatever the route holds, so
// a walk's draws do not depend on which commands it has.
struct MotionDraws {
  double run_speed_mps = 3.1;     // when `run` names none
  double run_cadence_hz = 2.8;    // steps per second
  double run_rest_s = 0.16;       // foot-flat to toe-off; the ground contact adds the landing's ~0.07 s
  double run_strike_scale = 2.5;  // the heel-strike ring, x the walking one
  bool run_forefoot = false;      // lands toe-first
  double crawl_speed_mps = 0.45;
  double crawl_knee_step_m = 0.30;
  std::array<double, 2> crawl_tilt_rad{0.7, 0.7};  // the inverted foot's angle to the floor
  std::array<double, 2> crawl_roll_rad{0.0, 0.0};  // onto its side
  double ladder_incline_rad = 1.4;  // from the horizontal
  double ladder_period_s = 1.0;     // per rung
  double ladder_ball_fraction = 0.65;  // where along the foot the rung bears
  double ladder_pitch_rad = -0.15;  // the walk's mean stance pitch on a rung (toe up)
  double kneel_pitch_rad = 1.3;     // the kneeling boot on its toe
  int kneel_foot = 0;
  static MotionDraws draw(Rng& rng);
};

class GaitPlan {
 public:
  // Builds footprints and timings for both feet (0 left, 1 right).
  // The firefighter motions (run, crawl, ladder, kneel) draw from
  // motion_rng only, so that walks without them are as they were.
  GaitPlan(const Scenario& scenario, const GaitParams& params, double initial_heading_rad,
           Rng rng, Rng motion_rng = Rng(0x6d6f74696f6eull));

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
  // The MotionCode of the route command in progress at t (the truth's
  // gt_motion): from when its first step starts (a stand or a kneel: once
  // the feet are together) to when the next command's does.
  int motion_code(double t_s) const;
  const MotionDraws& draws() const { return draws_; }

  const GaitParams& params() const { return params_; }

 private:
  // Between motions (the mid-stance roll and the heel rise included) and
  // during motion m.
  FootPose pose_at_rest(int foot, double t_s, const Eigen::Vector3d& r_point_foot,
                        const Eigen::Matrix3d& R_foot_from_body) const;
  FootPose pose_in_motion(const FootMotion& m, double t_s, const Eigen::Vector3d& r_point_foot,
                          const Eigen::Matrix3d& R_foot_from_body) const;
  FootPose pose_in_pose_motion(const FootMotion& m, double t_s, const Eigen::Vector3d& r_point_foot,
                               const Eigen::Matrix3d& R_foot_from_body) const;
  // A posed rest: after a kPose motion that does not end flat, or dragging
  // before one.
  FootPose pose_at_posed_rest(const FootMotion* last, const FootMotion* next, double rest_start_s, double t_s,
                              const Eigen::Vector3d& r_point_foot, const Eigen::Matrix3d& R_foot_from_body) const;

  GaitParams params_;
  std::array<std::vector<FootMotion>, 2> motions_;
  std::array<Eigen::Vector3d, 2> initial_heel_;
  std::array<double, 2> initial_yaw_{};
  double duration_s_ = 0.0;
  double route_length_m_ = 0.0;
  MotionDraws draws_;
  std::vector<std::pair<double, int>> motion_spans_;  // (start time, MotionCode), in time order
  mutable std::array<size_t, 2> cursor_{0, 0};
};

}  // namespace magstride::sim
