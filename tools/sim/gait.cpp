#include "tools/sim/gait.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace magstride::sim {

namespace {

constexpr double kDeg = M_PI / 180.0;
// Where in a posed motion (crawl, ladder) the boot is put down, for its ring.
constexpr double kPoseLandingFraction = 0.9;

bool fail(std::string& error, const std::string& origin, int line, const std::string& msg) {
  error = origin + ":" + std::to_string(line) + ": " + msg;
  return false;
}

bool parse_number(const std::string& tok, double& out) {
  char* end = nullptr;
  out = std::strtod(tok.c_str(), &end);
  return end != tok.c_str() && *end == '\0' && std::isfinite(out);
}

Jet2 jpow(Jet2 a, int n) {
  Jet2 r(1.0);
  for (int i = 0; i < n; ++i) r = r * a;
  return r;
}
// tau^a (1-tau)^b normalised to a peak of 1 (at tau = a/(a+b)).
Jet2 lobe(Jet2 tau, int a, int b) {
  const double p = double(a) / double(a + b);
  const double peak = std::pow(p, a) * std::pow(1.0 - p, b);
  return (1.0 / peak) * (jpow(tau, a) * jpow(Jet2(1.0) - tau, b));
}
// Septic smoothstep: 0 -> 1 with zero 1st..3rd derivatives at both ends.
Jet2 smoothstep7(Jet2 t) {
  const Jet2 t4 = jpow(t, 4);
  return t4 * (Jet2(35.0) + t * (Jet2(-84.0) + t * (Jet2(70.0) + t * Jet2(-20.0))));
}

// Quintic Hermite bases on [0, 1], C2 at both ends: h5 goes 0 -> 1 with zero
// rate and acceleration at both; hv starts at 0 with unit rate and zero
// acceleration and ends at 0 with zero rate and acceleration.
Jet2 h5(Jet2 s) { return jpow(s, 3) * (Jet2(10.0) + s * (Jet2(-15.0) + s * Jet2(6.0))); }
Jet2 hv(Jet2 s) { return s + jpow(s, 3) * (Jet2(-6.0) + s * (Jet2(8.0) + s * Jet2(-3.0))); }
// On [0, 1]: zero with all derivatives to the 7th at 0, and at 1 zero with
// unit rate and zero acceleration: a motion that ends turning at a rate.
Jet2 exit_ramp(Jet2 tau) {
  const Jet2 t8 = jpow(tau, 8), tm1 = tau - Jet2(1.0);
  return t8 * tm1 - 8.0 * (t8 * tm1 * tm1);
}
// Its mirror: zero with unit rate and zero acceleration at 0, zero with all
// derivatives to the 7th at 1: a motion that starts turning at a rate.
Jet2 entry_ramp(Jet2 tau) { return Jet2(0.0) - exit_ramp(Jet2(1.0) - tau); }

// A moving foot's pose from the jets of its point and rotation: position,
// velocity, acceleration, attitude and body rate (from R' dR/dt).
void set_moving_pose(const JVec3& p, const JMat3& R, const Eigen::Matrix3d& R_foot_from_body, FootPose& out) {
  out.pos_m = Eigen::Vector3d(p.x.v, p.y.v, p.z.v);
  out.vel_mps = Eigen::Vector3d(p.x.d, p.y.d, p.z.d);
  out.accel_mps2 = Eigen::Vector3d(p.x.dd, p.y.dd, p.z.dd);
  Eigen::Matrix3d Rv, Rd;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      Rv(i, j) = R.m[i][j].v;
      Rd(i, j) = R.m[i][j].d;
    }
  out.R_world_from_body = Rv * R_foot_from_body;
  const Eigen::Matrix3d W = out.R_world_from_body.transpose() * (Rd * R_foot_from_body);
  out.omega_b_radps = Eigen::Vector3d(0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)),
                                      0.5 * (W(1, 0) - W(0, 1)));
  out.still = false;
}

double wrap_pi(double a) {
  while (a > M_PI) a -= 2.0 * M_PI;
  while (a < -M_PI) a += 2.0 * M_PI;
  return a;
}

// Centre line: piecewise lines, arcs and stairs, parametrised by arclength S.
struct CentreSegment {
  double s0, s1;
  double x0, y0, heading0, curvature;
  double z0;
  int stairs;            // tread count (0: level)
  double rise, run;
  double dz;             // a ladder's climb: the floor at its end is this much higher
};

class CentreLine {
 public:
  void add(const RoutePrimitive& p) {
    CentreSegment seg{};
    seg.s0 = end_s_;
    seg.s1 = end_s_ + p.length_m;
    seg.x0 = x_; seg.y0 = y_; seg.heading0 = heading_; seg.z0 = z_;
    seg.curvature = p.kind == RoutePrimitive::kArc ? p.curvature_1pm : 0.0;
    seg.stairs = p.kind == RoutePrimitive::kStairs ? p.stair_count : 0;
    seg.rise = p.stair_rise_m;
    seg.run = p.stair_run_m;
    seg.dz = p.kind == RoutePrimitive::kLadder ? p.rung_count * p.rung_rise_m : 0.0;
    segs_.push_back(seg);
    double x, y, h;
    eval_xy(seg, seg.s1, x, y, h);
    x_ = x; y_ = y; heading_ = h;
    z_ = seg.z0 + (seg.stairs > 0 ? seg.stairs * seg.rise : 0.0);
    if (seg.dz != 0.0) z_ += seg.dz;
    end_s_ = seg.s1;
  }
  void start(double heading) { heading_ = heading; }
  double end_s() const { return end_s_; }

  // Position on the centre line, heading, and floor height at S.
  void at(double s, double& x, double& y, double& heading, double& z) const {
    const CentreSegment* seg = &segs_.back();
    for (const auto& c : segs_) {
      if (s <= c.s1 + 1e-9) { seg = &c; break; }
    }
    eval_xy(*seg, s, x, y, heading);
    z = seg->z0;
    if (seg->stairs > 0) {
      const double k = std::ceil((s - seg->s0) / seg->run - 1e-9);
      z += seg->rise * std::clamp(k, 0.0, double(seg->stairs));
    }
    if (seg->dz != 0.0 && s >= seg->s1 - 1e-9) z += seg->dz;  // off the ladder at its far end
  }

 private:
  static void eval_xy(const CentreSegment& c, double s, double& x, double& y, double& h) {
    const double d = s - c.s0;
    if (std::fabs(c.curvature) < 1e-12) {
      x = c.x0 + d * std::cos(c.heading0);
      y = c.y0 + d * std::sin(c.heading0);
      h = c.heading0;
    } else {
      const double k = c.curvature;
      h = c.heading0 + k * d;
      x = c.x0 + (std::sin(h) - std::sin(c.heading0)) / k;
      y = c.y0 - (std::cos(h) - std::cos(c.heading0)) / k;
    }
  }
  std::vector<CentreSegment> segs_;
  double end_s_ = 0.0, x_ = 0.0, y_ = 0.0, heading_ = 0.0, z_ = 0.0;
};

double step_length_m(double speed_mps) {
  // Step length grows with speed (Grieve's relation, roughly linear for adults).
  return std::clamp(0.30 + 0.32 * speed_mps, 0.35, 1.0);
}

}  // namespace

namespace {

// A command's numbers (the name's word and the stairs' direction are not).
bool line_numbers(const std::vector<std::string>& tok, std::vector<double>& num, std::string& why) {
  const std::string& cmd = tok[0];
  for (size_t i = 1; i < tok.size(); ++i) {
    double v;
    if (cmd == "name" || ((cmd == "stairs" || cmd == "ladder") && i == 1)) continue;
    if (!parse_number(tok[i], v)) {
      why = "not a number: '" + tok[i] + "'";
      return false;
    }
    num.push_back(v);
  }
  return true;
}

bool takes(const std::string& cmd, const std::vector<double>& num, size_t n, std::string& why) {
  if (num.size() == n) return true;
  why = "'" + cmd + "' takes " + std::to_string(n) + " number(s)";
  return false;
}

bool refuse(std::string& why, const std::string& msg) {
  why = msg;
  return false;
}

// name, rate_hz and speed: they set the scenario or the speed of the commands after them.
bool parse_setting(const std::vector<std::string>& tok, const std::vector<double>& num, Scenario& out,
                   double& speed_mps, std::string& why) {
  const std::string& cmd = tok[0];
  if (cmd == "name") {
    if (tok.size() != 2) return refuse(why, "'name' takes one word");
    out.name = tok[1];
  } else if (cmd == "rate_hz") {
    if (!takes(cmd, num, 1, why)) return false;
    if (num[0] < 50 || num[0] > 4000) return refuse(why, "rate_hz must be in [50, 4000]");
    out.rate_hz = num[0];
  } else {
    if (!takes(cmd, num, 1, why)) return false;
    if (num[0] < 0.2 || num[0] > 3.0) return refuse(why, "speed must be in [0.2, 3] m/s");
    speed_mps = num[0];
  }
  return true;
}

bool parse_stairs(const std::vector<std::string>& tok, const std::vector<double>& num, RoutePrimitive& p,
                  std::string& why) {
  if (tok.size() != 5 || (tok[1] != "up" && tok[1] != "down"))
    return refuse(why, "usage: stairs up|down COUNT RISE_M RUN_M");
  if (num[0] < 1 || num[0] != std::floor(num[0])) return refuse(why, "stair count must be a positive integer");
  if (num[1] <= 0 || num[1] > 0.25) return refuse(why, "stair rise must be in (0, 0.25] m");
  if (num[2] < 0.2 || num[2] > 0.45) return refuse(why, "stair run must be in [0.2, 0.45] m");
  p.kind = RoutePrimitive::kStairs;
  p.stair_count = int(num[0]);
  p.stair_rise_m = tok[1] == "up" ? num[1] : -num[1];
  p.stair_run_m = num[2];
  p.length_m = p.stair_count * p.stair_run_m;
  return true;
}

// run, crawl, ladder and kneel: the firefighter motions (docs/simulator.md, "Motions").
bool parse_motion(const std::vector<std::string>& tok, const std::vector<double>& num, RoutePrimitive& p,
                  std::string& why) {
  const std::string& cmd = tok[0];
  if (cmd == "run") {
    if (num.size() != 1 && num.size() != 2) return refuse(why, "usage: run DIST_M [SPEED_MPS]");
    if (num[0] <= 0) return refuse(why, "run length must be > 0");
    if (num.size() == 2 && (num[1] < 2.5 || num[1] > 4.0)) return refuse(why, "run speed must be in [2.5, 4] m/s");
    p.kind = RoutePrimitive::kRun;
    p.length_m = num[0];
    p.run_speed_mps = num.size() == 2 ? num[1] : 0.0;
  } else if (cmd == "crawl") {
    if (!takes(cmd, num, 1, why)) return false;
    if (num[0] < 0.5) return refuse(why, "crawl length must be >= 0.5 m");
    p.kind = RoutePrimitive::kCrawl;
    p.length_m = num[0];
  } else if (cmd == "ladder") {
    if (tok.size() != 4 || (tok[1] != "up" && tok[1] != "down"))
      return refuse(why, "usage: ladder up|down COUNT RISE_M");
    if (num[0] < 2 || num[0] > 60 || num[0] != std::floor(num[0]))
      return refuse(why, "ladder rung count must be an integer in [2, 60]");
    if (num[1] < 0.25 || num[1] > 0.35) return refuse(why, "ladder rung spacing must be in [0.25, 0.35] m");
    p.kind = RoutePrimitive::kLadder;
    p.rung_count = int(num[0]);
    p.rung_rise_m = tok[1] == "up" ? num[1] : -num[1];
  } else {
    if (!takes(cmd, num, 1, why)) return false;
    if (num[0] < 0 || num[0] > 600) return refuse(why, "kneel time must be in [0, 600] s");
    p.kind = RoutePrimitive::kKneel;
    p.stand_s = num[0];
  }
  return true;
}

// stand, walk, turn and stairs: one piece of the route each.
bool parse_route_command(const std::vector<std::string>& tok, const std::vector<double>& num, RoutePrimitive& p,
                         std::string& why) {
  const std::string& cmd = tok[0];
  if (cmd == "stand") {
    if (!takes(cmd, num, 1, why)) return false;
    if (num[0] < 0) return refuse(why, "stand time must be >= 0");
    p.kind = RoutePrimitive::kStand;
    p.stand_s = num[0];
  } else if (cmd == "walk") {
    if (!takes(cmd, num, 1, why)) return false;
    if (num[0] <= 0) return refuse(why, "walk length must be > 0");
    p.kind = RoutePrimitive::kLine;
    p.length_m = num[0];
  } else if (cmd == "turn") {
    if (!takes(cmd, num, 2, why)) return false;
    if (num[1] < 0.3) return refuse(why, "turn radius must be >= 0.3 m");
    p.kind = RoutePrimitive::kArc;
    p.length_m = std::fabs(num[0]) * kDeg * num[1];
    p.curvature_1pm = (num[0] >= 0 ? 1.0 : -1.0) / num[1];
    if (p.length_m <= 0) return refuse(why, "turn angle must not be 0");
  } else if (cmd == "stairs") {
    return parse_stairs(tok, num, p, why);
  } else if (cmd == "run" || cmd == "crawl" || cmd == "ladder" || cmd == "kneel") {
    return parse_motion(tok, num, p, why);
  } else {
    return refuse(why, "unknown command '" + cmd +
                           "' (name, rate_hz, speed, stand, walk, turn, stairs, run, crawl, ladder, kneel)");
  }
  return true;
}

}  // namespace

const char* motion_name(int code) {
  static const char* const kNames[kMotionCodeCount] = {"stand", "walk",      "stairs_up",   "stairs_down", "run",
                                                       "crawl", "ladder_up", "ladder_down", "kneel"};
  return code >= 0 && code < kMotionCodeCount ? kNames[code] : "unknown";
}

int motion_code(const RoutePrimitive& p) {
  switch (p.kind) {
    case RoutePrimitive::kStand: return kMotionStand;
    case RoutePrimitive::kLine:
    case RoutePrimitive::kArc: return kMotionWalk;
    case RoutePrimitive::kStairs: return p.stair_rise_m > 0 ? kMotionStairsUp : kMotionStairsDown;
    case RoutePrimitive::kRun: return kMotionRun;
    case RoutePrimitive::kCrawl: return kMotionCrawl;
    case RoutePrimitive::kLadder: return p.rung_rise_m > 0 ? kMotionLadderUp : kMotionLadderDown;
    case RoutePrimitive::kKneel: return kMotionKneel;
  }
  return kMotionStand;
}

bool parse_scenario_text(const std::string& text, const std::string& origin, Scenario& out,
                         std::string& error) {
  out = Scenario();
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  double speed = 1.3;
  while (std::getline(in, line)) {
    ++lineno;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::vector<std::string> tok;
    std::string t;
    while (ls >> t) tok.push_back(t);
    if (tok.empty()) continue;
    std::vector<double> num;
    std::string why;
    if (!line_numbers(tok, num, why)) return fail(error, origin, lineno, why);
    if (tok[0] == "name" || tok[0] == "rate_hz" || tok[0] == "speed") {
      if (!parse_setting(tok, num, out, speed, why)) return fail(error, origin, lineno, why);
      continue;
    }
    RoutePrimitive p;
    p.source_line = lineno;
    p.speed_mps = speed;
    if (!parse_route_command(tok, num, p, why)) return fail(error, origin, lineno, why);
    out.route.push_back(p);
  }
  if (out.route.empty()) return fail(error, origin, lineno, "scenario has no route commands");
  if (out.name.empty()) out.name = "unnamed";
  return true;
}

bool parse_scenario(const std::string& path, Scenario& out, std::string& error) {
  std::ifstream f(path);
  if (!f) {
    error = path + ": cannot open scenario file";
    return false;
  }
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_scenario_text(ss.str(), path, out, error);
}

namespace {

// Lays both feet's footprints and step timings along the centre line, one
// step at a time, alternating feet (the trailing foot moves).
class StepPlanner {
 public:
  StepPlanner(const CentreLine& line, const GaitParams& params, Rng& rng, Rng& motion_rng, const MotionDraws& draws)
      : line_(line), params_(params), rng_(rng), motion_rng_(motion_rng), draws_(draws) {
    for (int f = 0; f < 2; ++f) footprint(f, 0.0, 0.0, 0.0, heel_[f], yaw_[f]);
  }
  const Eigen::Vector3d& heel(int foot) const { return heel_[foot]; }
  double yaw(int foot) const { return yaw_[foot]; }
  double time_s() const { return t_; }
  std::array<std::vector<FootMotion>, 2>& motions() { return motions_; }

  // Steps along one line, arc or flight of stairs from s_start_m to s_end_m.
  void walk(const RoutePrimitive& p, double s_start_m, double s_end_m) {
    if (p.kind == RoutePrimitive::kStairs) {
      const double period = params_.stair_step_period_s * (p.stair_rise_m < 0 ? 0.9 : 1.0);
      for (int j = 1; j <= p.stair_count; ++j) step(mover(), s_start_m + (j - 0.5) * p.stair_run_m, period, false);
      return;
    }
    const double s_lead = std::max(s_foot_[0], s_foot_[1]);
    const double L = s_end_m - s_lead;
    if (!(L > 1e-6)) return;
    const int n = std::max(1, int(std::lround(L / step_length_m(p.speed_mps))));
    const double ds = L / n;
    for (int i = 1; i <= n; ++i) step(mover(), s_lead + i * ds, ds / p.speed_mps, false);
  }
  void stand(double stand_s) {
    close_feet();
    t_ += stand_s;
  }
  void run(const RoutePrimitive& p, double s_end_m);
  void crawl(double s_start_m, double s_end_m);
  void ladder(const RoutePrimitive& p, double s_start_m, double s_end_m);
  void kneel(double hold_s);
  // Brings the trailing foot beside the other.
  void close_feet() {
    if (std::fabs(s_foot_[0] - s_foot_[1]) > 1e-9) {
      const int mover = s_foot_[0] < s_foot_[1] ? 0 : 1;
      step(mover, s_foot_[1 - mover], last_period_, true);
      // Let the closing motion finish before the stand starts counting.
      t_ += (params_.motion_fraction - 1.0) * last_period_;
    }
  }

 private:
  void footprint(int foot, double s, double lateral_jitter, double yaw_jitter, Eigen::Vector3d& heel,
                 double& yaw) const {
    double x, y, h, z;
    line_.at(s, x, y, h, z);
    const double side = foot == 0 ? 1.0 : -1.0;  // left foot on the left
    const double off = side * (0.5 * params_.lateral_spacing_m + lateral_jitter);
    heel = Eigen::Vector3d(x - off * std::sin(h), y + off * std::cos(h), z);
    yaw = h + yaw_jitter;
  }
  int mover() const {
    if (std::fabs(s_foot_[0] - s_foot_[1]) < 1e-9) return next_foot_;
    return s_foot_[0] < s_foot_[1] ? 0 : 1;
  }
  void step(int mover, double target_s, double period, bool closing) {
    const double jt = 1.0 + rng_.normal(params_.step_jitter);
    const double p = period * std::clamp(jt, 0.8, 1.2);
    // Yaw jitter first, then lateral: a seed's walk depends on the order,
    // so it is fixed here rather than left to a call's argument evaluation.
    const double yaw_jitter_rad = rng_.normal(1.5 * kDeg);
    const double lateral_jitter_m = closing ? 0.0 : rng_.normal(0.01);
    Eigen::Vector3d to;
    double to_yaw;
    footprint(mover, target_s, lateral_jitter_m, yaw_jitter_rad, to, to_yaw);
    FootMotion m;
    m.t_start_s = t_;
    m.duration_s = params_.motion_fraction * p;
    m.heel_from_m = heel_[mover];
    m.heel_to_m = to;
    m.yaw_from_rad = yaw_[mover];
    m.yaw_to_rad = yaw_[mover] + wrap_pi(to_yaw - yaw_[mover]);
    const double scale = closing ? 0.6 : 1.0;
    m.clearance_m = params_.clearance_m * scale * (1.0 + rng_.normal(0.1));
    m.toe_off_pitch_rad = params_.toe_off_pitch_rad * scale * (1.0 + rng_.normal(0.08));
    m.heel_strike_pitch_rad = params_.heel_strike_pitch_rad * scale * (1.0 + rng_.normal(0.08));
    m.roll_rad = params_.roll_rad * (1.0 + rng_.normal(0.2)) * (mover == 0 ? -1.0 : 1.0);
    m.heel_rise_pitch_rad = params_.heel_rise_pitch_rad * scale;
    m.heel_rise_exit_rate_radps =
        params_.heel_rise_s > 0.0 ? params_.heel_rise_exit_factor * m.heel_rise_pitch_rad / params_.heel_rise_s : 0.0;
    m.stance_roll_rad = params_.stance_roll_rad * scale;
    m.heel_rise_s = params_.heel_rise_s;
    commit_step(mover, m, target_s, p);
  }
  void commit_step(int mover, const FootMotion& m, double target_s, double p) {
    motions_[mover].push_back(m);
    heel_[mover] = m.heel_to_m;
    yaw_[mover] = m.yaw_to_rad;
    s_foot_[mover] = target_s;
    busy_until_[mover] = m.t_start_s + m.duration_s;
    t_ += p;
    last_period_ = p;
    next_foot_ = 1 - mover;
  }

  // The firefighter motions (docs/simulator.md, "Motions").
  struct PoseMove {
    FootRest to;  // its contact point is the point the foot moves about
    double duration_s = 1.0, advance_s = 1.0;  // the motion; the time until the planner's next one
    Eigen::Vector3d bump_m = Eigen::Vector3d::Zero();
    double pitch_bump_rad = 0.0, roll_bump_rad = 0.0;
    Eigen::Vector3d pre_drag_m = Eigen::Vector3d::Zero();
    double pre_drag_pitch_rad = 0.0;
    bool ends_flat = false;
    double strike_scale = 0.0;  // a landing's ring (x the walking heel strike's) near its end; 0: none
  };
  void run_step(int mover, double target_s, double period_s);
  void pose_move(int foot, const PoseMove& mv);
  void settle(double rest_s) { t_ = std::max({t_, busy_until_[0], busy_until_[1]}) + rest_s; }
  FootRest rest_of(int foot) const;
  // A point beside the centre line at s, lateral_m to its left, and the line's heading there.
  Eigen::Vector3d line_point(double s, double lateral_m, double& heading) const;
  FootRest flat_rest(int foot, double s, bool facing_back) const;
  FootRest crawl_rest(int foot, double s, double yaw_near);
  FootRest rung_rest(int foot, double s, double z, bool facing_back, double yaw_near);
  void crawl_steps(double s_origin, double length_m);
  void ladder_step(int foot, const FootRest& to, bool ends_flat, double facing_rad);
  void turn_in_place(double s, double facing_rad, double turn_rad);
  double side(int foot) const { return foot == 0 ? 1.0 : -1.0; }

  const CentreLine& line_;
  const GaitParams& params_;
  Rng& rng_;
  Rng& motion_rng_;
  const MotionDraws& draws_;
  std::array<std::vector<FootMotion>, 2> motions_;
  std::array<bool, 2> flat_{true, true};  // on the sole, level: heel_ and yaw_ say where
  std::array<FootRest, 2> rest_;          // otherwise
  std::array<double, 2> busy_until_{0.0, 0.0};
  std::array<double, 2> s_foot_{0.0, 0.0};  // where along the centre line each foot stands
  std::array<Eigen::Vector3d, 2> heel_;
  std::array<double, 2> yaw_{};
  double t_ = params_.start_still_s;
  int next_foot_ = 1;  // the right foot leads off
  double last_period_ = 0.55;
};

Eigen::Matrix3d rest_rotation(const FootRest& r) {
  return (Eigen::AngleAxisd(r.yaw_rad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(r.pitch_rad, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(r.roll_rad, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}
// The same rest described about another point of the foot.
FootRest about(const FootRest& r, const Eigen::Vector3d& point_foot_m) {
  FootRest out = r;
  out.contact_world_m = r.contact_world_m + rest_rotation(r) * (point_foot_m - r.contact_foot_m);
  out.contact_foot_m = point_foot_m;
  return out;
}
double near_yaw(double ref_rad, double yaw_rad) { return ref_rad + wrap_pi(yaw_rad - ref_rad); }

FootRest StepPlanner::rest_of(int foot) const {
  if (!flat_[foot]) return rest_[foot];
  FootRest r;
  r.contact_world_m = heel_[foot];
  r.yaw_rad = yaw_[foot];
  return r;
}

Eigen::Vector3d StepPlanner::line_point(double s, double lateral_m, double& heading) const {
  double x, y, z;
  line_.at(s, x, y, heading, z);
  return Eigen::Vector3d(x - lateral_m * std::sin(heading), y + lateral_m * std::cos(heading), z);
}

// On the sole, level, heel on the footprint at s; facing back along the
// line (down a ladder) the feet's sides swap.
FootRest StepPlanner::flat_rest(int foot, double s, bool facing_back) const {
  double h;
  FootRest r;
  const double lateral = side(foot) * 0.5 * params_.lateral_spacing_m * (facing_back ? -1.0 : 1.0);
  r.contact_world_m = line_point(s, lateral, h);
  r.yaw_rad = near_yaw(rest_of(foot).yaw_rad, h + (facing_back ? M_PI : 0.0));
  return r;
}

// Hands and knees: the boot inverted, toe cap on the floor at s, the sole
// facing up and back, heel raised, maybe rolled onto its side.
FootRest StepPlanner::crawl_rest(int foot, double s, double yaw_near) {
  Rng& r = motion_rng_;
  double h;
  FootRest rest;
  rest.contact_foot_m = Eigen::Vector3d(params_.foot_length_m, 0.0, 0.05);  // the top of the toe cap
  rest.contact_world_m = line_point(s, side(foot) * (0.5 * params_.lateral_spacing_m + r.normal(0.01)), h);
  rest.yaw_rad = near_yaw(yaw_near, h + r.normal(2.0 * kDeg));
  rest.pitch_rad = M_PI - (draws_.crawl_tilt_rad[size_t(foot)] + r.normal(0.04));
  rest.roll_rad = draws_.crawl_roll_rad[size_t(foot)] + r.normal(0.05);
  return rest;
}

// The ball or arch on a rung, the foot pitched (drawn per step, never level).
FootRest StepPlanner::rung_rest(int foot, double s, double z, bool facing_back, double yaw_near) {
  Rng& r = motion_rng_;
  double h;
  FootRest rest;
  rest.contact_foot_m = Eigen::Vector3d(draws_.ladder_ball_fraction * params_.foot_length_m, 0.0, 0.0);
  const double lateral = side(foot) * 0.5 * params_.lateral_spacing_m * (facing_back ? -1.0 : 1.0);
  rest.contact_world_m = line_point(s, lateral, h);
  rest.contact_world_m.z() = z;
  rest.yaw_rad = near_yaw(yaw_near, h + (facing_back ? M_PI : 0.0) + r.normal(3.0 * kDeg));
  double pitch = std::clamp(draws_.ladder_pitch_rad + r.normal(0.08), -0.40, 0.25);
  if (std::fabs(pitch) < 0.06) pitch = std::copysign(0.06, pitch);
  rest.pitch_rad = pitch;
  rest.roll_rad = r.normal(0.03);
  return rest;
}

void StepPlanner::pose_move(int foot, const PoseMove& mv) {
  constexpr double kMinRest_s = 0.05;
  FootMotion m;
  m.kind = FootMotion::kPose;
  m.t_start_s = std::max(t_, busy_until_[size_t(foot)] + kMinRest_s);
  m.duration_s = mv.duration_s;
  m.from_rest = about(rest_of(foot), mv.to.contact_foot_m);
  m.from_rest.contact_world_m += mv.pre_drag_m;
  m.from_rest.pitch_rad += mv.pre_drag_pitch_rad;
  m.to_rest = mv.to;
  m.ends_flat = mv.ends_flat;
  m.bump_m = mv.bump_m;
  m.pitch_bump_rad = mv.pitch_bump_rad;
  m.roll_bump_rad = mv.roll_bump_rad;
  m.pre_drag_m = mv.pre_drag_m;
  m.pre_drag_pitch_rad = mv.pre_drag_pitch_rad;
  m.heel_strike_scale = mv.strike_scale;
  m.heel_from_m = about(m.from_rest, Eigen::Vector3d::Zero()).contact_world_m;
  m.heel_to_m = about(m.to_rest, Eigen::Vector3d::Zero()).contact_world_m;
  m.yaw_from_rad = m.from_rest.yaw_rad;
  m.yaw_to_rad = m.to_rest.yaw_rad;
  m.clearance_m = m.toe_off_pitch_rad = m.heel_strike_pitch_rad = m.roll_rad = 0.0;
  motions_[size_t(foot)].push_back(m);
  busy_until_[size_t(foot)] = m.t_start_s + m.duration_s;
  t_ = m.t_start_s + mv.advance_s;
  flat_[size_t(foot)] = mv.ends_flat;
  rest_[size_t(foot)] = mv.to;
  if (mv.ends_flat) {
    heel_[size_t(foot)] = m.heel_to_m;
    yaw_[size_t(foot)] = m.yaw_to_rad;
  }
}

// A running step: a walking foot motion whose swing outlasts the step
// period (a flight phase), a short rolling stance, a harder landing. Its
// draws are the motion stream's.
void StepPlanner::run_step(int mover, double target_s, double period_s) {
  Rng& r = motion_rng_;
  const double p = period_s * std::clamp(1.0 + r.normal(0.02), 0.9, 1.1);
  const double rest_s = std::clamp(draws_.run_rest_s * (1.0 + r.normal(0.1)), 0.08, 0.6 * p);
  const double yaw_jitter_rad = r.normal(1.5 * kDeg);
  const double lateral_jitter_m = r.normal(0.01);
  Eigen::Vector3d to;
  double to_yaw;
  footprint(mover, target_s, lateral_jitter_m, yaw_jitter_rad, to, to_yaw);
  FootMotion m;
  m.t_start_s = t_;
  m.duration_s = 2.0 * p - rest_s;
  m.heel_from_m = heel_[size_t(mover)];
  m.heel_to_m = to;
  m.yaw_from_rad = yaw_[size_t(mover)];
  m.yaw_to_rad = yaw_[size_t(mover)] + wrap_pi(to_yaw - yaw_[size_t(mover)]);
  m.clearance_m = 0.14 * (1.0 + r.normal(0.1));
  m.toe_off_pitch_rad = 0.95 * (1.0 + r.normal(0.08));
  m.heel_strike_pitch_rad = (draws_.run_forefoot ? -0.15 : 0.30) * (1.0 + r.normal(0.1));
  m.roll_rad = params_.roll_rad * (1.0 + r.normal(0.2)) * (mover == 0 ? -1.0 : 1.0);
  // No heel rise (fit_heel_rises_after_runs): the stance rolls about a
  // contact that crosses the sole in the ~0.13 s rest, by less than a
  // walk's (0.043 rad there shakes the sensor by ~2 g).
  m.heel_rise_pitch_rad = 0.0;
  m.heel_rise_s = 0.0;
  m.heel_rise_exit_rate_radps = 0.0;
  m.stance_roll_rad = 0.03;
  m.heel_strike_scale = draws_.run_strike_scale;
  m.after_run = true;
  commit_step(mover, m, target_s, p);
}

void StepPlanner::run(const RoutePrimitive& p, double s_end_m) {
  const double v = p.run_speed_mps > 0.0 ? p.run_speed_mps : draws_.run_speed_mps;
  const double s_lead = std::max(s_foot_[0], s_foot_[1]);
  const double L = s_end_m - s_lead;
  if (!(L > 1e-6)) return;
  const int n = std::max(1, int(std::lround(L / (v / draws_.run_cadence_hz))));
  const double ds = L / n;
  for (int i = 1; i <= n; ++i) run_step(mover(), s_lead + i * ds, ds / v);
}

void StepPlanner::kneel(double hold_s) {
  Rng& r = motion_rng_;
  close_feet();
  settle(0.2);
  const int f = draws_.kneel_foot;
  const Eigen::Vector3d toe(params_.foot_length_m, 0.0, 0.0);
  const FootRest standing = about(rest_of(f), toe);
  // Down: the kneeling leg's boot steps back onto its toes, heel up.
  PoseMove down;
  down.to = standing;
  const double back_m = r.uniform(0.30, 0.42);
  down.to.contact_world_m -= back_m * Eigen::Vector3d(std::cos(standing.yaw_rad), std::sin(standing.yaw_rad), 0.0);
  down.to.pitch_rad = draws_.kneel_pitch_rad + r.normal(0.05);
  down.to.roll_rad = r.normal(0.08);
  down.to.yaw_rad += r.normal(3.0 * kDeg);
  down.duration_s = down.advance_s = r.uniform(0.9, 1.3);
  down.bump_m = Eigen::Vector3d(0.0, 0.0, 0.06);
  pose_move(f, down);
  t_ += hold_s;
  // Up: back onto the sole where it stood.
  PoseMove up;
  up.to = standing;
  up.duration_s = up.advance_s = r.uniform(0.9, 1.3);
  up.bump_m = Eigen::Vector3d(0.0, 0.0, 0.06);
  up.ends_flat = true;
  pose_move(f, up);
  settle(0.3);
}

// Knee steps along the line: the inverted feet follow the knees, the toes
// dragging through each short "stance".
void StepPlanner::crawl_steps(double s_origin, double length_m) {
  Rng& r = motion_rng_;
  const double ds = 0.5 * draws_.crawl_knee_step_m;  // each foot moves a knee step, the feet alternating
  const int n = std::max(1, int(std::lround(length_m / ds)));
  const double step_m = length_m / n, period_s = step_m / draws_.crawl_speed_mps;
  for (int i = 1; i <= n + 1; ++i) {
    const int f = i % 2 == 1 ? 1 : 0;
    const double s = s_origin + std::min(i, n) * step_m;  // the last brings the trailing foot alongside
    PoseMove mv;
    mv.to = crawl_rest(f, s, rest_of(f).yaw_rad);
    const double dir = rest_of(f).yaw_rad;
    mv.duration_s = 1.5 * period_s * (1.0 + r.normal(0.05));
    mv.advance_s = period_s * (1.0 + r.normal(0.03));
    mv.bump_m = Eigen::Vector3d(0.0, 0.0, r.uniform(0.01, 0.03));
    mv.pitch_bump_rad = r.normal(0.10) + 0.10;
    mv.roll_bump_rad = r.normal(0.05);
    mv.pre_drag_m = r.uniform(0.005, 0.025) * Eigen::Vector3d(std::cos(dir), std::sin(dir), 0.0);
    mv.pre_drag_pitch_rad = r.normal(0.02);
    // The toe put down: PyShoe's crawls peak at 5-6 g, 4-5 m/s^2 off 1 g
    // in the 95th percentile of their motion.
    mv.strike_scale = 1.0;
    pose_move(f, mv);
  }
}

void StepPlanner::crawl(double s_start_m, double s_end_m) {
  Rng& r = motion_rng_;
  close_feet();
  settle(0.2);
  const Eigen::Vector3d sole_toe(params_.foot_length_m, 0.0, 0.0);
  // Down onto the knees: each foot turns over about its toe and slides
  // back, to lie behind the knee, inverted.
  const double s_origin = s_start_m - 0.10;
  for (int f : {1, 0}) {
    PoseMove down;
    down.to = about(crawl_rest(f, s_origin - r.uniform(0.0, 0.05), rest_of(f).yaw_rad), sole_toe);
    down.duration_s = r.uniform(1.1, 1.5);
    down.advance_s = 0.6 * down.duration_s;
    down.bump_m = Eigen::Vector3d(0.0, 0.0, 0.05);
    pose_move(f, down);
  }
  settle(0.3);
  crawl_steps(s_origin, s_end_m - s_start_m);
  settle(0.2);
  // Up: onto the soles again, heels on the line's end.
  for (int f : {1, 0}) {
    PoseMove up;
    up.to = about(flat_rest(f, s_end_m, false), sole_toe);
    const double dir = rest_of(f).yaw_rad;
    up.pre_drag_m = r.uniform(0.005, 0.025) * Eigen::Vector3d(std::cos(dir), std::sin(dir), 0.0);
    up.duration_s = r.uniform(1.1, 1.5);
    up.advance_s = 0.6 * up.duration_s;
    up.bump_m = Eigen::Vector3d(0.0, 0.0, 0.05);
    up.ends_flat = true;
    pose_move(f, up);
  }
  s_foot_ = {s_end_m, s_end_m};
  settle(0.3);
}

// One rung (or off the ladder): the foot swings out from the ladder and up
// (or down), pitching toe-down as it lifts.
void StepPlanner::ladder_step(int foot, const FootRest& to, bool ends_flat, double facing_rad) {
  Rng& r = motion_rng_;
  PoseMove mv;
  mv.to = to;
  const double period_s = draws_.ladder_period_s * (1.0 + r.normal(0.05));
  mv.duration_s = 0.7 * period_s;
  mv.advance_s = period_s;
  mv.bump_m = Eigen::Vector3d(-0.10 * std::cos(facing_rad), -0.10 * std::sin(facing_rad), 0.06);
  mv.pitch_bump_rad = 0.25 + r.normal(0.05);
  mv.roll_bump_rad = r.normal(0.03);
  mv.ends_flat = ends_flat;
  mv.strike_scale = 0.5;  // the boot set on a rung
  pose_move(foot, mv);
}

// On the spot, in four quarter steps (the leading foot first), about the
// centre line's point at s.
void StepPlanner::turn_in_place(double s, double facing_rad, double turn_rad) {
  Rng& r = motion_rng_;
  double h;
  const Eigen::Vector3d pivot = line_point(s, 0.0, h);
  for (int i = 1; i <= 4; ++i) {
    const int f = (i % 2 == 1) == (turn_rad > 0) ? 0 : 1;
    const double facing = facing_rad + 0.5 * turn_rad * double((i + 1) / 2);
    PoseMove mv;
    const double lateral = side(f) * 0.5 * params_.lateral_spacing_m;
    mv.to.contact_world_m = pivot + Eigen::Vector3d(-lateral * std::sin(facing), lateral * std::cos(facing), 0.0);
    mv.to.yaw_rad = near_yaw(rest_of(f).yaw_rad, facing + r.normal(2.0 * kDeg));
    mv.duration_s = r.uniform(0.5, 0.6);
    mv.advance_s = 0.8 * mv.duration_s;
    mv.bump_m = Eigen::Vector3d(0.0, 0.0, 0.04);
    mv.ends_flat = true;
    pose_move(f, mv);
  }
}

void StepPlanner::ladder(const RoutePrimitive& p, double s_start_m, double s_end_m) {
  close_feet();
  settle(0.3);
  const int n = p.rung_count;
  const double rise = std::fabs(p.rung_rise_m), lean = rise / std::tan(draws_.ladder_incline_rad);
  const double ball_m = draws_.ladder_ball_fraction * params_.foot_length_m;
  double h;
  const double z0 = line_point(s_start_m, 0.0, h).z();
  if (p.rung_rise_m > 0) {
    // Up, facing the ladder: rung k at k rises, the feet on alternate rungs,
    // then onto the floor at the top.
    for (int j = 1; j <= n + 1; ++j) {
      const int f = j % 2 == 1 ? 1 : 0;
      if (j < n)
        ladder_step(f, rung_rest(f, s_start_m + ball_m + 0.08 + j * lean, z0 + j * rise, false, rest_of(f).yaw_rad),
                    false, h);
      else
        ladder_step(f, about(flat_rest(f, s_end_m, false), Eigen::Vector3d(ball_m, 0.0, 0.0)), true, h);
    }
  } else {
    // Down: turn to face the ladder, back down it, off it, turn round.
    turn_in_place(s_start_m, h, M_PI);
    settle(0.3);
    const double s_edge = s_start_m + 0.25;
    for (int j = 1; j <= n + 1; ++j) {
      const int f = j % 2 == 1 ? 1 : 0;
      const double facing = h + M_PI;
      if (j < n)
        ladder_step(f, rung_rest(f, s_edge + j * lean, z0 - j * rise, true, rest_of(f).yaw_rad), false, facing);
      else
        ladder_step(f, about(flat_rest(f, s_end_m, true), Eigen::Vector3d(ball_m, 0.0, 0.0)), true, facing);
    }
    settle(0.3);
    turn_in_place(s_end_m, h + M_PI, M_PI);
  }
  s_foot_ = {s_end_m, s_end_m};
  settle(0.3);
}


// Walking rests are rolled through from landing to heel rise; a longer
// rest (a stand) rolls only in its last stance_roll_max_s, from still.
void link_stance_rolls(std::vector<FootMotion>& ms, double stance_roll_max_s) {
  for (size_t k = 1; k < ms.size(); ++k) {
    const double rest = ms[k].t_start_s - (ms[k - 1].t_start_s + ms[k - 1].duration_s);
    if (ms[k].stance_roll_rad != 0.0 && rest > 0.0 && rest <= stance_roll_max_s &&
        ms[k - 1].kind == FootMotion::kStep) {
      ms[k].roll_entry_rate_radps = ms[k].stance_roll_rad / rest;
      ms[k - 1].landing_exit_rate_radps = ms[k].roll_entry_rate_radps;
    }
  }
}

// A run's stance is shorter than a walk's heel rise: a step whose rest is
// too short for its heel rise (a run's, or a walk's or a stop's straight
// after one) goes without, the stance roll's contact then crossing the
// whole rest (a heel rise squeezed into a run's ~0.05 s shook the sensor
// by 10 g).
void fit_heel_rises_after_runs(std::vector<FootMotion>& ms) {
  for (size_t k = 1; k < ms.size(); ++k) {
    if (ms[k].kind != FootMotion::kStep || !(ms[k - 1].after_run || ms[k].after_run)) continue;
    const double rest = ms[k].t_start_s - (ms[k - 1].t_start_s + ms[k - 1].duration_s);
    if (ms[k].heel_rise_s <= 0.35 * rest) continue;
    ms[k].heel_rise_s = ms[k].heel_rise_pitch_rad = ms[k].heel_rise_exit_rate_radps = 0.0;
  }
}

// The horizontal length a ladder command takes along the centre line.
double ladder_length_m(const RoutePrimitive& p, const GaitParams& params, const MotionDraws& d) {
  const double lean_m = std::fabs(p.rung_rise_m) / std::tan(d.ladder_incline_rad);
  const double ball_m = d.ladder_ball_fraction * params.foot_length_m;
  if (p.rung_rise_m > 0) return ball_m + 0.08 + p.rung_count * lean_m + 0.30;
  return 0.25 + p.rung_count * lean_m + ball_m + 0.20;
}

}  // namespace

MotionDraws MotionDraws::draw(Rng& rng) {
  MotionDraws d;
  d.run_speed_mps = rng.uniform(2.7, 3.6);
  d.run_cadence_hz = rng.uniform(2.6, 3.1);
  d.run_rest_s = rng.uniform(0.13, 0.20);
  d.run_strike_scale = rng.uniform(2.0, 3.5);
  d.run_forefoot = rng.uniform() < 0.3;
  d.crawl_speed_mps = rng.uniform(0.3, 0.6);
  d.crawl_knee_step_m = rng.uniform(0.26, 0.34);
  const bool on_side = rng.uniform() < 0.35;
  for (int f = 0; f < 2; ++f) {
    // PyShoe's crawls rest with the sensor's z axis 24 deg off straight down.
    d.crawl_tilt_rad[size_t(f)] = rng.uniform(0.30, 0.80);
    // Onto its outer side (left boot rolled to its left: -roll), or inverted.
    const double outward = f == 0 ? -1.0 : 1.0;
    d.crawl_roll_rad[size_t(f)] = on_side ? outward * rng.uniform(0.9, 1.3) : rng.normal(0.25);
  }
  d.ladder_incline_rad = rng.uniform(75.0, 89.0) * kDeg;
  d.ladder_period_s = rng.uniform(0.8, 1.2);
  d.ladder_ball_fraction = rng.uniform(0.55, 0.72);
  d.ladder_pitch_rad = std::clamp(-0.12 + rng.normal(0.08), -0.35, 0.15);
  d.kneel_pitch_rad = rng.uniform(1.1, 1.45);
  d.kneel_foot = rng.uniform() < 0.5 ? 0 : 1;
  return d;
}

GaitPlan::GaitPlan(const Scenario& scenario, const GaitParams& params, double initial_heading_rad,
                   Rng rng, Rng motion_rng)
    : params_(params) {
  draws_ = MotionDraws::draw(motion_rng);
  std::vector<RoutePrimitive> route = scenario.route;
  for (auto& p : route)
    if (p.kind == RoutePrimitive::kLadder) p.length_m = ladder_length_m(p, params_, draws_);
  CentreLine line;
  line.start(initial_heading_rad);
  for (const auto& p : route) {
    if (p.kind != RoutePrimitive::kStand && p.kind != RoutePrimitive::kKneel) line.add(p);
  }
  route_length_m_ = line.end_s();

  StepPlanner planner(line, params_, rng, motion_rng, draws_);
  for (int f = 0; f < 2; ++f) {
    initial_heel_[f] = planner.heel(f);
    initial_yaw_[f] = planner.yaw(f);
  }
  double s_prim_start = 0.0;
  for (const auto& p : route) {
    const int code = sim::motion_code(p);
    // Those that start from standing start once the feet are together.
    const bool from_standing = p.kind == RoutePrimitive::kStand || p.kind == RoutePrimitive::kKneel ||
                               p.kind == RoutePrimitive::kCrawl || p.kind == RoutePrimitive::kLadder;
    if (from_standing) planner.close_feet();
    motion_spans_.emplace_back(planner.time_s(), code);
    if (p.kind == RoutePrimitive::kStand) {
      planner.stand(p.stand_s);
      continue;
    }
    if (p.kind == RoutePrimitive::kKneel) {
      planner.kneel(p.stand_s);
      continue;
    }
    const double s_end = s_prim_start + p.length_m;
    if (p.kind == RoutePrimitive::kRun) planner.run(p, s_end);
    else if (p.kind == RoutePrimitive::kCrawl) planner.crawl(s_prim_start, s_end);
    else if (p.kind == RoutePrimitive::kLadder) planner.ladder(p, s_prim_start, s_end);
    else planner.walk(p, s_prim_start, s_end);
    s_prim_start = s_end;
  }
  planner.close_feet();
  if (motion_spans_.empty() || motion_spans_.back().second != kMotionStand)
    motion_spans_.emplace_back(planner.time_s(), int(kMotionStand));
  duration_s_ = planner.time_s() + 0.5;
  motions_ = std::move(planner.motions());
  for (auto& ms : motions_) {
    fit_heel_rises_after_runs(ms);
    link_stance_rolls(ms, params_.stance_roll_max_s);
  }
}

int GaitPlan::motion_code(double t_s) const {
  const auto after = std::upper_bound(motion_spans_.begin(), motion_spans_.end(), t_s,
                                      [](double t, const std::pair<double, int>& span) { return t < span.first; });
  return after == motion_spans_.begin() ? int(kMotionStand) : std::prev(after)->second;
}

int GaitPlan::motion_index(int foot, double t_s) const {
  const auto& ms = motions_[foot];
  size_t& c = cursor_[foot];
  if (c >= ms.size() || (c > 0 && ms[c].t_start_s > t_s)) c = 0;
  while (c + 1 < ms.size() && ms[c + 1].t_start_s <= t_s) ++c;
  if (c < ms.size() && ms[c].t_start_s <= t_s && t_s <= ms[c].t_start_s + ms[c].duration_s)
    return int(c);
  return -1;
}

namespace {

// How a foot at rest turns before its next motion: the mid-stance roll, then
// the heel rise; pitch about a contact (contact_x, 0, 0) on the ground.
struct StanceTurn {
  Jet2 pitch{0.0};
  Jet2 contact_x{0.0};
  bool moving = false, heel_rising = false;
};

StanceTurn stance_turn(const GaitParams& params, const FootMotion& next, double rest_start_s, double t_s) {
  const double L = params.foot_length_m;
  StanceTurn turn;
  turn.contact_x = Jet2(L);
  const double t_motion = next.t_start_s;
  const double t_rise = t_motion - next.heel_rise_s;
  const double entry = next.roll_entry_rate_radps;
  const double t_roll = entry > 0.0 ? rest_start_s : std::max(rest_start_s, t_motion - params.stance_roll_max_s);
  if (next.stance_roll_rad != 0.0 && t_motion > t_roll && t_s > t_roll) {
    // Pitch 0 -> stance_roll by the motion's start, entered at the rate
    // the landing left it with (or from still), the contact from
    // the heel to the forefoot by the heel rise's start; C2 throughout.
    const double span = t_motion - t_roll;
    const Jet2 sr((t_s - t_roll) / span, 1.0 / span, 0.0);
    turn.pitch += next.stance_roll_rad * h5(sr) + (entry * span) * hv(sr);
    if (t_rise > t_roll && t_s < t_rise) {
      const double cspan = t_rise - t_roll;
      turn.contact_x = L * smoothstep7(Jet2((t_s - t_roll) / cspan, 1.0 / cspan, 0.0));
    }
    turn.moving = true;
  }
  const double u = next.heel_rise_s > 0.0 ? (t_s - t_rise) / next.heel_rise_s : 0.0;
  if (u > 0.0 && next.heel_rise_pitch_rad != 0.0) {
    // Pitch about the toe, 0 -> heel_rise_pitch from rest, ending at
    // the exit rate with zero acceleration (C2 with rest before and with
    // the motion, which starts there turning at that rate). The ramp
    // only acts near the end (u^8), so the rise starts as slowly as
    // without it; the rate stays >= 0 throughout (checked numerically
    // for factors up to 2).
    const Jet2 uj(u, 1.0 / next.heel_rise_s, 0.0);
    turn.pitch += next.heel_rise_pitch_rad * smoothstep7(uj) +
                  (next.heel_rise_exit_rate_radps * next.heel_rise_s) * exit_ramp(uj);
    turn.moving = turn.heel_rising = true;
  }
  return turn;
}

}  // namespace

FootPose GaitPlan::pose(int foot, double t_s, const Eigen::Vector3d& r_point_foot,
                        const Eigen::Matrix3d& R_foot_from_body) const {
  const int mi = motion_index(foot, t_s);
  if (mi < 0) return pose_at_rest(foot, t_s, r_point_foot, R_foot_from_body);
  const FootMotion& m = motions_[foot][size_t(mi)];
  if (m.kind == FootMotion::kPose) return pose_in_pose_motion(m, t_s, r_point_foot, R_foot_from_body);
  return pose_in_motion(m, t_s, r_point_foot, R_foot_from_body);
}

FootPose GaitPlan::pose_at_rest(int foot, double t_s, const Eigen::Vector3d& r_point_foot,
                                const Eigen::Matrix3d& R_foot_from_body) const {
  const auto& ms = motions_[foot];
  FootPose out;
  // At rest on the footprint of the last motion that ended before t.
  Eigen::Vector3d heel = initial_heel_[foot];
  double yaw = initial_yaw_[foot];
  double rest_start_s = 0.0;
  const FootMotion* last = nullptr;
  for (size_t k = cursor_[foot] + 1; k-- > 0;) {
    if (k < ms.size() && ms[k].t_start_s + ms[k].duration_s < t_s) {
      last = &ms[k];
      heel = ms[k].heel_to_m;
      yaw = ms[k].yaw_to_rad;
      rest_start_s = ms[k].t_start_s + ms[k].duration_s;
      if (ms[k].kind == FootMotion::kStep) {
        out.heel_strike_time_s = ms[k].t_start_s + 0.85 * ms[k].duration_s;
        out.heel_strike_scale = ms[k].heel_strike_scale;
      } else if (ms[k].heel_strike_scale > 0.0) {
        out.heel_strike_time_s = ms[k].t_start_s + kPoseLandingFraction * ms[k].duration_s;
        out.heel_strike_scale = ms[k].heel_strike_scale;
      }
      break;
    }
  }
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  // The motion to come, if its mid-stance roll or heel rise has begun.
  const FootMotion* next = nullptr;
  for (size_t k = cursor_[foot]; k < ms.size() && k <= cursor_[foot] + 1; ++k)
    if (ms[k].t_start_s > t_s) {
      next = &ms[k];
      break;
    }
  const bool dragging = next && next->kind == FootMotion::kPose &&
                        (next->pre_drag_m.squaredNorm() > 0.0 || next->pre_drag_pitch_rad != 0.0);
  if (dragging || (last && last->kind == FootMotion::kPose && !last->ends_flat)) {
    FootPose posed = pose_at_posed_rest(last, dragging ? next : nullptr, rest_start_s, t_s, r_point_foot,
                                        R_foot_from_body);
    posed.heel_strike_time_s = out.heel_strike_time_s;  // its ring rings on
    posed.heel_strike_scale = out.heel_strike_scale;
    return posed;
  }
  const StanceTurn turn = next ? stance_turn(params_, *next, rest_start_s, t_s) : StanceTurn();
  if (turn.moving) {
    // Rolling: the contact's point on the sole and on the ground move
    // together, so the foot point r sits at G + R (r - c).
    const Jet2& contact_x = turn.contact_x;
    const JMat3 Rj = rot_z(Jet2(yaw)) * rot_y(turn.pitch);
    const Jet2 cy = Jet2(std::cos(yaw)), sy = Jet2(std::sin(yaw));
    const JVec3 ground{Jet2(heel.x()) + cy * contact_x, Jet2(heel.y()) + sy * contact_x, Jet2(heel.z())};
    const JVec3 rel{Jet2(r_point_foot.x()) - contact_x, Jet2(r_point_foot.y()), Jet2(r_point_foot.z())};
    const JVec3 p = ground + Rj * rel;
    set_moving_pose(p, Rj, R_foot_from_body, out);
    // The truth's stance label: on the ground at rest, rolling included
    // (it is the stance phase; its small motion is what the ZUPTs get
    // wrong), the heel rise excluded (the push-off has begun).
    out.still = !turn.heel_rising;
    return out;
  }
  out.pos_m = heel + R * r_point_foot;
  out.vel_mps.setZero();
  out.accel_mps2.setZero();
  out.R_world_from_body = R * R_foot_from_body;
  out.omega_b_radps.setZero();
  out.still = true;
  return out;
}

FootPose GaitPlan::pose_in_motion(const FootMotion& m, double t_s, const Eigen::Vector3d& r_point_foot,
                                  const Eigen::Matrix3d& R_foot_from_body) const {
  FootPose out;
  out.heel_strike_time_s = m.t_start_s + 0.85 * m.duration_s;
  out.heel_strike_scale = m.heel_strike_scale;
  const Jet2 tau((t_s - m.t_start_s) / m.duration_s, 1.0 / m.duration_s, 0.0);
  const Jet2 h = smoothstep7(tau);
  const Jet2 bump = lobe(tau, 3, 3);
  const Jet2 pitch = m.toe_off_pitch_rad * lobe(tau, 3, 9) - m.heel_strike_pitch_rad * lobe(tau, 17, 3) +
                     (m.heel_rise_pitch_rad + m.stance_roll_rad) * (Jet2(1.0) - h) +
                     (m.landing_exit_rate_radps * m.duration_s) * exit_ramp(tau) +
                     (m.heel_rise_exit_rate_radps * m.duration_s) * entry_ramp(tau);
  const Jet2 roll = m.roll_rad * bump;
  const Jet2 yaw = Jet2(m.yaw_from_rad) + (m.yaw_to_rad - m.yaw_from_rad) * h;
  const JMat3 R = rot_z(yaw) * rot_y(pitch) * rot_x(roll);

  const double L = params_.foot_length_m;
  const Eigen::Vector3d toe0 =
      m.heel_from_m + Eigen::AngleAxisd(m.yaw_from_rad, Eigen::Vector3d::UnitZ()) * Eigen::Vector3d(L, 0, 0);
  const Eigen::Vector3d dX = m.heel_to_m - toe0;
  JVec3 X{Jet2(toe0.x()) + dX.x() * h, Jet2(toe0.y()) + dX.y() * h,
          Jet2(toe0.z()) + dX.z() * h + m.clearance_m * bump};
  const Jet2 one_minus_w = Jet2(1.0) - h;
  const JVec3 r_rel{Jet2(r_point_foot.x()) - L * one_minus_w, Jet2(r_point_foot.y()),
                    Jet2(r_point_foot.z())};
  const JVec3 p = X + R * r_rel;

  set_moving_pose(p, R, R_foot_from_body, out);
  return out;
}

namespace {

JVec3 jvec(const Eigen::Vector3d& v) { return {Jet2(v.x()), Jet2(v.y()), Jet2(v.z())}; }
JVec3 operator*(const Eigen::Vector3d& v, Jet2 s) { return {s * Jet2(v.x()), s * Jet2(v.y()), s * Jet2(v.z())}; }

// The pose of the foot point r with the rest's contact at C, turned by
// yaw, pitch and roll (jets): C + R (r - c).
void set_posed(const JVec3& C, const Eigen::Vector3d& contact_foot_m, Jet2 yaw, Jet2 pitch, Jet2 roll,
               const Eigen::Vector3d& r_point_foot, const Eigen::Matrix3d& R_foot_from_body, FootPose& out) {
  const JMat3 R = rot_z(yaw) * rot_y(pitch) * rot_x(roll);
  const JVec3 p = C + R * jvec(r_point_foot - contact_foot_m);
  set_moving_pose(p, R, R_foot_from_body, out);
}

}  // namespace

FootPose GaitPlan::pose_at_posed_rest(const FootMotion* last, const FootMotion* next, double rest_start_s, double t_s,
                                      const Eigen::Vector3d& r_point_foot,
                                      const Eigen::Matrix3d& R_foot_from_body) const {
  FootPose out;
  if (next) {
    // Sliding into the next motion's start, from rest to rest (h5: C2 at
    // both ends): the dragging toe of a crawl.
    const FootRest& a = next->from_rest;
    const double span = next->t_start_s - rest_start_s;
    const Jet2 w = Jet2(1.0) - h5(Jet2((t_s - rest_start_s) / span, 1.0 / span, 0.0));
    const JVec3 C = jvec(a.contact_world_m) - next->pre_drag_m * w;
    set_posed(C, a.contact_foot_m, Jet2(a.yaw_rad), Jet2(a.pitch_rad) - next->pre_drag_pitch_rad * w,
              Jet2(a.roll_rad), r_point_foot, R_foot_from_body, out);
  } else {
    const FootRest& a = last->to_rest;
    set_posed(jvec(a.contact_world_m), a.contact_foot_m, Jet2(a.yaw_rad), Jet2(a.pitch_rad), Jet2(a.roll_rad),
              r_point_foot, R_foot_from_body, out);
  }
  out.still = true;
  return out;
}

FootPose GaitPlan::pose_in_pose_motion(const FootMotion& m, double t_s, const Eigen::Vector3d& r_point_foot,
                                       const Eigen::Matrix3d& R_foot_from_body) const {
  FootPose out;
  const Jet2 tau((t_s - m.t_start_s) / m.duration_s, 1.0 / m.duration_s, 0.0);
  const Jet2 h = smoothstep7(tau);
  const Jet2 bump = lobe(tau, 3, 3);
  const FootRest &a = m.from_rest, &b = m.to_rest;
  const JVec3 C = jvec(a.contact_world_m) + (b.contact_world_m - a.contact_world_m) * h + m.bump_m * bump;
  const Jet2 yaw = Jet2(a.yaw_rad) + (b.yaw_rad - a.yaw_rad) * h;
  const Jet2 pitch = Jet2(a.pitch_rad) + (b.pitch_rad - a.pitch_rad) * h + m.pitch_bump_rad * bump;
  const Jet2 roll = Jet2(a.roll_rad) + (b.roll_rad - a.roll_rad) * h + m.roll_bump_rad * bump;
  set_posed(C, b.contact_foot_m, yaw, pitch, roll, r_point_foot, R_foot_from_body, out);
  if (m.heel_strike_scale > 0.0) {
    out.heel_strike_time_s = m.t_start_s + kPoseLandingFraction * m.duration_s;
    out.heel_strike_scale = m.heel_strike_scale;
  }
  return out;
}

}  // namespace magstride::sim
