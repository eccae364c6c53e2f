#include "tools/sim/gait.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace magstride::sim {

namespace {

constexpr double kDeg = M_PI / 180.0;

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
    segs_.push_back(seg);
    double x, y, h;
    eval_xy(seg, seg.s1, x, y, h);
    x_ = x; y_ = y; heading_ = h;
    z_ = seg.z0 + (seg.stairs > 0 ? seg.stairs * seg.rise : 0.0);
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
    if (cmd == "name" || (cmd == "stairs" && i == 1)) continue;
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
  } else {
    return refuse(why, "unknown command '" + cmd + "' (name, rate_hz, speed, stand, walk, turn, stairs)");
  }
  return true;
}

}  // namespace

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
  StepPlanner(const CentreLine& line, const GaitParams& params, Rng& rng) : line_(line), params_(params), rng_(rng) {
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
    motions_[mover].push_back(m);
    heel_[mover] = to;
    yaw_[mover] = m.yaw_to_rad;
    s_foot_[mover] = target_s;
    t_ += p;
    last_period_ = p;
    next_foot_ = 1 - mover;
  }

  const CentreLine& line_;
  const GaitParams& params_;
  Rng& rng_;
  std::array<std::vector<FootMotion>, 2> motions_;
  std::array<double, 2> s_foot_{0.0, 0.0};  // where along the centre line each foot stands
  std::array<Eigen::Vector3d, 2> heel_;
  std::array<double, 2> yaw_{};
  double t_ = params_.start_still_s;
  int next_foot_ = 1;  // the right foot leads off
  double last_period_ = 0.55;
};

// Walking rests are rolled through from landing to heel rise; a longer
// rest (a stand) rolls only in its last stance_roll_max_s, from still.
void link_stance_rolls(std::vector<FootMotion>& ms, double stance_roll_max_s) {
  for (size_t k = 1; k < ms.size(); ++k) {
    const double rest = ms[k].t_start_s - (ms[k - 1].t_start_s + ms[k - 1].duration_s);
    if (ms[k].stance_roll_rad != 0.0 && rest > 0.0 && rest <= stance_roll_max_s) {
      ms[k].roll_entry_rate_radps = ms[k].stance_roll_rad / rest;
      ms[k - 1].landing_exit_rate_radps = ms[k].roll_entry_rate_radps;
    }
  }
}

}  // namespace

GaitPlan::GaitPlan(const Scenario& scenario, const GaitParams& params, double initial_heading_rad,
                   Rng rng)
    : params_(params) {
  CentreLine line;
  line.start(initial_heading_rad);
  for (const auto& p : scenario.route) {
    if (p.kind != RoutePrimitive::kStand) line.add(p);
  }
  route_length_m_ = line.end_s();

  StepPlanner planner(line, params_, rng);
  for (int f = 0; f < 2; ++f) {
    initial_heel_[f] = planner.heel(f);
    initial_yaw_[f] = planner.yaw(f);
  }
  double s_prim_start = 0.0;
  for (const auto& p : scenario.route) {
    if (p.kind == RoutePrimitive::kStand) {
      planner.stand(p.stand_s);
      continue;
    }
    const double s_end = s_prim_start + p.length_m;
    planner.walk(p, s_prim_start, s_end);
    s_prim_start = s_end;
  }
  planner.close_feet();
  duration_s_ = planner.time_s() + 0.5;
  motions_ = std::move(planner.motions());
  for (auto& ms : motions_) link_stance_rolls(ms, params_.stance_roll_max_s);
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
  const double t_rise = t_motion - params.heel_rise_s;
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
  const double u = params.heel_rise_s > 0.0 ? (t_s - t_rise) / params.heel_rise_s : 0.0;
  if (u > 0.0 && next.heel_rise_pitch_rad != 0.0) {
    // Pitch about the toe, 0 -> heel_rise_pitch from rest, ending at
    // the exit rate with zero acceleration (C2 with rest before and with
    // the motion, which starts there turning at that rate). The ramp
    // only acts near the end (u^8), so the rise starts as slowly as
    // without it; the rate stays >= 0 throughout (checked numerically
    // for factors up to 2).
    const Jet2 uj(u, 1.0 / params.heel_rise_s, 0.0);
    turn.pitch += next.heel_rise_pitch_rad * smoothstep7(uj) +
                  (next.heel_rise_exit_rate_radps * params.heel_rise_s) * exit_ramp(uj);
    turn.moving = turn.heel_rising = true;
  }
  return turn;
}

}  // namespace

FootPose GaitPlan::pose(int foot, double t_s, const Eigen::Vector3d& r_point_foot,
                        const Eigen::Matrix3d& R_foot_from_body) const {
  const int mi = motion_index(foot, t_s);
  if (mi < 0) return pose_at_rest(foot, t_s, r_point_foot, R_foot_from_body);
  return pose_in_motion(motions_[foot][size_t(mi)], t_s, r_point_foot, R_foot_from_body);
}

FootPose GaitPlan::pose_at_rest(int foot, double t_s, const Eigen::Vector3d& r_point_foot,
                                const Eigen::Matrix3d& R_foot_from_body) const {
  const auto& ms = motions_[foot];
  FootPose out;
  // At rest on the footprint of the last motion that ended before t.
  Eigen::Vector3d heel = initial_heel_[foot];
  double yaw = initial_yaw_[foot];
  double rest_start_s = 0.0;
  for (size_t k = cursor_[foot] + 1; k-- > 0;) {
    if (k < ms.size() && ms[k].t_start_s + ms[k].duration_s < t_s) {
      heel = ms[k].heel_to_m;
      yaw = ms[k].yaw_to_rad;
      rest_start_s = ms[k].t_start_s + ms[k].duration_s;
      out.heel_strike_time_s = ms[k].t_start_s + 0.85 * ms[k].duration_s;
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

}  // namespace magstride::sim
