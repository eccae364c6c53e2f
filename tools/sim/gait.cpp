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
    const std::string& cmd = tok[0];
    std::vector<double> num;
    for (size_t i = 1; i < tok.size(); ++i) {
      double v;
      if (cmd == "name" || (cmd == "stairs" && i == 1)) continue;
      if (!parse_number(tok[i], v)) return fail(error, origin, lineno, "not a number: '" + tok[i] + "'");
      num.push_back(v);
    }
    auto want = [&](size_t n) {
      if (num.size() != n) {
        fail(error, origin, lineno, "'" + cmd + "' takes " + std::to_string(n) + " number(s)");
        return false;
      }
      return true;
    };
    RoutePrimitive p;
    p.source_line = lineno;
    p.speed_mps = speed;
    if (cmd == "name") {
      if (tok.size() != 2) return fail(error, origin, lineno, "'name' takes one word");
      out.name = tok[1];
      continue;
    } else if (cmd == "rate_hz") {
      if (!want(1)) return false;
      if (num[0] < 50 || num[0] > 4000) return fail(error, origin, lineno, "rate_hz must be in [50, 4000]");
      out.rate_hz = num[0];
      continue;
    } else if (cmd == "speed") {
      if (!want(1)) return false;
      if (num[0] < 0.2 || num[0] > 3.0) return fail(error, origin, lineno, "speed must be in [0.2, 3] m/s");
      speed = num[0];
      continue;
    } else if (cmd == "stand") {
      if (!want(1)) return false;
      if (num[0] < 0) return fail(error, origin, lineno, "stand time must be >= 0");
      p.kind = RoutePrimitive::kStand;
      p.stand_s = num[0];
    } else if (cmd == "walk") {
      if (!want(1)) return false;
      if (num[0] <= 0) return fail(error, origin, lineno, "walk length must be > 0");
      p.kind = RoutePrimitive::kLine;
      p.length_m = num[0];
    } else if (cmd == "turn") {
      if (!want(2)) return false;
      if (num[1] < 0.3) return fail(error, origin, lineno, "turn radius must be >= 0.3 m");
      p.kind = RoutePrimitive::kArc;
      p.length_m = std::fabs(num[0]) * kDeg * num[1];
      p.curvature_1pm = (num[0] >= 0 ? 1.0 : -1.0) / num[1];
      if (p.length_m <= 0) return fail(error, origin, lineno, "turn angle must not be 0");
    } else if (cmd == "stairs") {
      if (tok.size() != 5 || (tok[1] != "up" && tok[1] != "down"))
        return fail(error, origin, lineno, "usage: stairs up|down COUNT RISE_M RUN_M");
      if (num[0] < 1 || num[0] != std::floor(num[0])) return fail(error, origin, lineno, "stair count must be a positive integer");
      if (num[1] <= 0 || num[1] > 0.25) return fail(error, origin, lineno, "stair rise must be in (0, 0.25] m");
      if (num[2] < 0.2 || num[2] > 0.45) return fail(error, origin, lineno, "stair run must be in [0.2, 0.45] m");
      p.kind = RoutePrimitive::kStairs;
      p.stair_count = int(num[0]);
      p.stair_rise_m = tok[1] == "up" ? num[1] : -num[1];
      p.stair_run_m = num[2];
      p.length_m = p.stair_count * p.stair_run_m;
    } else {
      return fail(error, origin, lineno, "unknown command '" + cmd + "' (name, rate_hz, speed, stand, walk, turn, stairs)");
    }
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

GaitPlan::GaitPlan(const Scenario& scenario, const GaitParams& params, double initial_heading_rad,
                   Rng rng)
    : params_(params) {
  CentreLine line;
  line.start(initial_heading_rad);
  for (const auto& p : scenario.route) {
    if (p.kind != RoutePrimitive::kStand) line.add(p);
  }
  route_length_m_ = line.end_s();

  auto footprint = [&](int foot, double s, double lateral_jitter, double yaw_jitter,
                       Eigen::Vector3d& heel, double& yaw) {
    double x, y, h, z;
    line.at(s, x, y, h, z);
    const double side = foot == 0 ? 1.0 : -1.0;  // left foot on the left
    const double off = side * (0.5 * params_.lateral_spacing_m + lateral_jitter);
    heel = Eigen::Vector3d(x - off * std::sin(h), y + off * std::cos(h), z);
    yaw = h + yaw_jitter;
  };

  std::array<double, 2> s_foot{0.0, 0.0};
  std::array<Eigen::Vector3d, 2> heel;
  std::array<double, 2> yaw{};
  for (int f = 0; f < 2; ++f) {
    footprint(f, 0.0, 0.0, 0.0, heel[f], yaw[f]);
    initial_heel_[f] = heel[f];
    initial_yaw_[f] = yaw[f];
  }
  double t = params_.start_still_s;
  int next_foot = 1;  // the right foot leads off
  double last_period = 0.55;

  auto step = [&](int mover, double target_s, double period, bool closing) {
    const double jt = 1.0 + rng.normal(params_.step_jitter);
    const double p = period * std::clamp(jt, 0.8, 1.2);
    Eigen::Vector3d to;
    double to_yaw;
    footprint(mover, target_s, closing ? 0.0 : rng.normal(0.01), rng.normal(1.5 * kDeg), to, to_yaw);
    FootMotion m;
    m.t_start_s = t;
    m.duration_s = params_.motion_fraction * p;
    m.heel_from_m = heel[mover];
    m.heel_to_m = to;
    m.yaw_from_rad = yaw[mover];
    m.yaw_to_rad = yaw[mover] + wrap_pi(to_yaw - yaw[mover]);
    const double scale = closing ? 0.6 : 1.0;
    m.clearance_m = params_.clearance_m * scale * (1.0 + rng.normal(0.1));
    m.toe_off_pitch_rad = params_.toe_off_pitch_rad * scale * (1.0 + rng.normal(0.08));
    m.heel_strike_pitch_rad = params_.heel_strike_pitch_rad * scale * (1.0 + rng.normal(0.08));
    m.roll_rad = params_.roll_rad * (1.0 + rng.normal(0.2)) * (mover == 0 ? -1.0 : 1.0);
    m.heel_rise_pitch_rad = params_.heel_rise_pitch_rad * scale;
    m.heel_rise_exit_rate_radps =
        params_.heel_rise_s > 0.0 ? params_.heel_rise_exit_factor * m.heel_rise_pitch_rad / params_.heel_rise_s : 0.0;
    m.stance_roll_rad = params_.stance_roll_rad * scale;
    motions_[mover].push_back(m);
    heel[mover] = to;
    yaw[mover] = m.yaw_to_rad;
    s_foot[mover] = target_s;
    t += p;
    last_period = p;
    next_foot = 1 - mover;
  };
  auto mover_for = [&]() {
    if (std::fabs(s_foot[0] - s_foot[1]) < 1e-9) return next_foot;
    return s_foot[0] < s_foot[1] ? 0 : 1;
  };
  auto close_feet = [&]() {
    if (std::fabs(s_foot[0] - s_foot[1]) > 1e-9) {
      const int mover = s_foot[0] < s_foot[1] ? 0 : 1;
      step(mover, s_foot[1 - mover], last_period, true);
      // Let the closing motion finish before the stand starts counting.
      t += (params_.motion_fraction - 1.0) * last_period;
    }
  };

  double s_prim_start = 0.0;
  for (const auto& p : scenario.route) {
    if (p.kind == RoutePrimitive::kStand) {
      close_feet();
      t += p.stand_s;
      continue;
    }
    const double s_end = s_prim_start + p.length_m;
    if (p.kind == RoutePrimitive::kStairs) {
      const double period = params_.stair_step_period_s * (p.stair_rise_m < 0 ? 0.9 : 1.0);
      for (int j = 1; j <= p.stair_count; ++j) {
        step(mover_for(), s_prim_start + (j - 0.5) * p.stair_run_m, period, false);
      }
    } else {
      const double s_lead = std::max(s_foot[0], s_foot[1]);
      const double L = s_end - s_lead;
      if (L > 1e-6) {
        const int n = std::max(1, int(std::lround(L / step_length_m(p.speed_mps))));
        const double ds = L / n;
        for (int i = 1; i <= n; ++i) {
          step(mover_for(), s_lead + i * ds, ds / p.speed_mps, false);
        }
      }
    }
    s_prim_start = s_end;
  }
  close_feet();
  duration_s_ = t + 0.5;

  // Walking rests are rolled through from landing to heel rise; a longer
  // rest (a stand) rolls only in its last stance_roll_max_s, from still.
  for (auto& ms : motions_)
    for (size_t k = 1; k < ms.size(); ++k) {
      const double rest = ms[k].t_start_s - (ms[k - 1].t_start_s + ms[k - 1].duration_s);
      if (ms[k].stance_roll_rad != 0.0 && rest > 0.0 && rest <= params_.stance_roll_max_s) {
        ms[k].roll_entry_rate_radps = ms[k].stance_roll_rad / rest;
        ms[k - 1].landing_exit_rate_radps = ms[k].roll_entry_rate_radps;
      }
    }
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

FootPose GaitPlan::pose(int foot, double t_s, const Eigen::Vector3d& r_point_foot,
                        const Eigen::Matrix3d& R_foot_from_body) const {
  const int mi = motion_index(foot, t_s);
  const auto& ms = motions_[foot];
  FootPose out;
  if (mi < 0) {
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
    const double L = params_.foot_length_m;
    Jet2 pitch(0.0);
    Jet2 contact_x(L);  // the foot turns about (contact_x, 0, 0), on the ground
    bool moving = false, heel_rising = false;
    if (next) {
      const double t_motion = next->t_start_s;
      const double t_rise = t_motion - params_.heel_rise_s;
      const double entry = next->roll_entry_rate_radps;
      const double t_roll = entry > 0.0 ? rest_start_s : std::max(rest_start_s, t_motion - params_.stance_roll_max_s);
      if (next->stance_roll_rad != 0.0 && t_motion > t_roll && t_s > t_roll) {
        // Pitch 0 -> stance_roll by the motion's start, entered at the rate
        // the landing left it with (or from still), the contact from
        // the heel to the forefoot by the heel rise's start; C2 throughout.
        const double span = t_motion - t_roll;
        const Jet2 sr((t_s - t_roll) / span, 1.0 / span, 0.0);
        pitch += next->stance_roll_rad * h5(sr) + (entry * span) * hv(sr);
        if (t_rise > t_roll && t_s < t_rise) {
          const double cspan = t_rise - t_roll;
          contact_x = L * smoothstep7(Jet2((t_s - t_roll) / cspan, 1.0 / cspan, 0.0));
        }
        moving = true;
      }
      const double u = params_.heel_rise_s > 0.0 ? (t_s - t_rise) / params_.heel_rise_s : 0.0;
      if (u > 0.0 && next->heel_rise_pitch_rad != 0.0) {
        // Pitch about the toe, 0 -> heel_rise_pitch from rest, ending at
        // the exit rate with zero acceleration (C2 with rest before and with
        // the motion, which starts there turning at that rate). The ramp
        // only acts near the end (u^8): the rise's slow start is as it was;
        // the rate stays >= 0 throughout (checked numerically for factors
        // up to 2).
        const Jet2 uj(u, 1.0 / params_.heel_rise_s, 0.0);
        pitch += next->heel_rise_pitch_rad * smoothstep7(uj) +
                 (next->heel_rise_exit_rate_radps * params_.heel_rise_s) * exit_ramp(uj);
        moving = heel_rising = true;
      }
    }
    if (moving) {
      // Rolling: the contact's point on the sole and on the ground move
      // together, so the foot point r sits at G + R (r - c).
      const JMat3 Rj = rot_z(Jet2(yaw)) * rot_y(pitch);
      const Jet2 cy = Jet2(std::cos(yaw)), sy = Jet2(std::sin(yaw));
      const JVec3 ground{Jet2(heel.x()) + cy * contact_x, Jet2(heel.y()) + sy * contact_x, Jet2(heel.z())};
      const JVec3 rel{Jet2(r_point_foot.x()) - contact_x, Jet2(r_point_foot.y()), Jet2(r_point_foot.z())};
      const JVec3 p = ground + Rj * rel;
      set_moving_pose(p, Rj, R_foot_from_body, out);
      // The truth's stance label: on the ground at rest, rolling included
      // (it is the stance phase; its small motion is what the ZUPTs get
      // wrong), the heel rise excluded (the push-off has begun).
      out.still = !heel_rising;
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
  const FootMotion& m = ms[size_t(mi)];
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
