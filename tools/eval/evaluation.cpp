#include "tools/eval/evaluation.h"

#include <algorithm>
#include <filesystem>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "common/nav/earth.h"
#include "common/pipeline/pipeline_defaults.h"
#include "common/pipeline/settings.h"
#include "tools/common/params_file.h"
#include "tools/eval/fit_truth.h"
#include "tools/eval/motion_figures.h"

namespace magstride::eval {

double median_dt_s(const std::vector<int64_t>& t) {
  std::vector<int64_t> d;
  for (size_t i = 1; i < t.size(); ++i)
    if (t[i] > t[i - 1]) d.push_back(t[i] - t[i - 1]);
  if (d.empty()) return 0.0;
  std::nth_element(d.begin(), d.begin() + long(d.size() / 2), d.end());
  return double(d[d.size() / 2]) * 1e-6;
}

namespace {

using Eigen::Vector3d;
using nlohmann::json;

json num_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

void note_issue(EvalResult& out, int foot, size_t row, const char* kind) {
  SampleIssues& s = out.issues[foot];
  ++s.count[kind];
  auto& rows = s.first_rows[kind];
  if (rows.size() < SampleIssues::kFirstRows) rows.push_back(row);
}

template <typename T>
void allocate_tracks(const PipelineConfig<T>& cfg, size_t n, EvalResult& out) {
  for (int f = 0; f < kFootCount; ++f) {
    auto& tr = out.feet[f];
    tr.present = cfg.foot_present[f];
    if (!tr.present) continue;
    tr.pos_nav_m.assign(n, Vector3d::Zero());
    tr.yaw_nav_rad.assign(n, 0.0);
    tr.q_nav_from_body.assign(n, Eigen::Quaterniond::Identity());
    tr.stance.assign(n, 0);
    tr.still.assign(n, 0);
    tr.zv_statistic.assign(n, std::nan(""));
    tr.zv_threshold.assign(n, std::nan(""));
  }
}

// Recording row k as the pipeline's input (the still overrides aside).
template <typename T>
void set_sensor_input(const rec::Recording& rec, size_t k, const PipelineConfig<T>& cfg, PipelineInput<T>& in) {
  in.time_us = rec.time_us[k];
  for (int f = 0; f < kFootCount; ++f) {
    if (!cfg.foot_present[f]) continue;
    in.imu[f].time_us = rec.time_us[k];
    in.imu[f].accel_b_mps2 = rec.feet[f].accel_mps2[k].template cast<T>();
    in.imu[f].gyro_b_radps = rec.feet[f].gyro_radps[k].template cast<T>();
  }
  // A missing magnetometer sample is `nan` in the format: no reading, not a
  // bad one. A present one goes through the pipeline's screen.
  in.mag_valid = rec.feet[1].has_mag && !rec.feet[1].mag_uT[k].hasNaN();
  if (in.mag_valid) in.mag_uT = rec.feet[1].mag_uT[k].template cast<T>();
  in.mag_age_us = in.mag_valid ? rec::mag_age_us(rec, k) : 0;
}

// The recording row an output is about: `pushed` holds the rows the screen
// took, the output lags them by the navigator's delay.
size_t lagged_row(const std::vector<size_t>& pushed, size_t delay) { return pushed[pushed.size() - 1 - delay]; }

template <typename T>
FitRecord fit_record(const RelPoseFitResult<T>& fit, long index, long segment_start, bool applied) {
  FitRecord fr;
  fr.index = index;
  fr.segment_start = segment_start;
  fr.status = int(fit.status);
  fr.applied = applied;
  fr.T_c_m = fit.T_c_m.template cast<double>();
  fr.rot_c_rad = fit.rot_c_rad.template cast<double>();
  fr.pivot_m = fit.pivot_n_m.template cast<double>();
  fr.kind = int(fit.kind);
  fr.rms_uT = double(fit.rms_uT);
  fr.used = fit.used_samples;
  return fr;
}

// Each foot's output stored at the row it is about.
template <typename T>
void store_outputs(const NavPipeline<T>& nav, const PipelineOutput<T>& o, const std::vector<size_t> pushed[],
                   std::vector<uint8_t> filled[], EvalResult& out) {
  for (int f = 0; f < kFootCount; ++f) {
    if (!out.feet[f].present) continue;
    const auto& fo = o.foot[f];
    if (!fo.valid) continue;
    const size_t idx = lagged_row(pushed[f], size_t(nav.foot(f).delay()));
    auto& tr = out.feet[f];
    tr.pos_nav_m[idx] = fo.state.pos_n_m.template cast<double>();
    tr.q_nav_from_body[idx] = fo.state.q_nav_from_body.template cast<double>();
    const Eigen::Matrix3d C = tr.q_nav_from_body[idx].toRotationMatrix();
    tr.yaw_nav_rad[idx] = std::atan2(C(1, 0), C(0, 0));
    tr.stance[idx] = fo.in_stance ? 1 : 0;
    tr.still[idx] = fo.still ? 1 : 0;
    tr.zv_statistic[idx] = double(nav.foot(f).detector().statistic());
    tr.zv_threshold[idx] = double(nav.foot(f).detector().threshold());
    filled[f][idx] = 1;
    if (fo.aligned && tr.align_index < 0) tr.align_index = long(idx);
    if (f == kRightFoot && out.merge_index < 0 && nav.corrector().merged()) out.merge_index = long(idx);
  }
}

// Rows no output covered (samples the screen dropped, the last look-ahead)
// carry the previous estimate forward.
void carry_forward(const std::vector<uint8_t> filled[], EvalResult& out) {
  for (int f = 0; f < kFootCount; ++f) {
    auto& tr = out.feet[f];
    if (!tr.present) continue;
    for (size_t k = 1; k < filled[f].size(); ++k) {
      if (filled[f][k]) continue;
      tr.pos_nav_m[k] = tr.pos_nav_m[k - 1];
      tr.yaw_nav_rad[k] = tr.yaw_nav_rad[k - 1];
      tr.q_nav_from_body[k] = tr.q_nav_from_body[k - 1];
      tr.stance[k] = tr.stance[k - 1];
      tr.still[k] = tr.still[k - 1];
    }
  }
}

template <typename T>
void collect_counters(const NavPipeline<T>& nav, EvalResult& out) {
  out.fits = nav.corrector().counters();
  for (int f = 0; f < kFootCount; ++f) {
    if (!out.feet[f].present) continue;
    out.feet[f].counters = nav.foot(f).counters();
    // Rows dropped for their time are the screen's now (repeated and
    // backwards stamps); the navigator's own check stays behind it.
    out.feet[f].counters.zero_dt += nav.screen(f).counters().repeated_time;
    out.feet[f].counters.negative_dt += nav.screen(f).counters().time_backwards;
    out.feet[f].counters.samples += nav.screen(f).counters().dropped();
    out.feet[f].gyro_clip = nav.foot(f).gyro_clip_counters();
    out.feet[f].accel_clip = nav.foot(f).accel_clip_counters();
  }
}

// Every row goes to the pipeline, whose sample screen decides (one rule for
// every input). Outputs lag the inputs by the navigator's delay
// (FootNavigator::delay: the detector's look-ahead, the clip repair's when
// on); each is stored at the index of the sample it is about.
template <typename T>
void run_navigation(const rec::Recording& rec, const PipelineConfig<double>& cfg_d,
                    const std::vector<uint8_t>& zv_labels, EvalResult& out) {
  const PipelineConfig<T> cfg = cast_config<T>(cfg_d);
  NavPipeline<T> nav(cfg);
  const size_t n = rec.rows;
  allocate_tracks(cfg, n, out);
  long seg_start = -1;
  std::vector<size_t> pushed[kFootCount];  // a row the screen drops is taken back out
  std::vector<uint8_t> filled[kFootCount];
  for (int f = 0; f < kFootCount; ++f) filled[f].assign(n, 0);
  PipelineInput<T> in;
  for (size_t k = 0; k < n; ++k) {
    set_sensor_input(rec, k, cfg, in);
    for (int f = 0; f < kFootCount; ++f) {
      if (!cfg.foot_present[f]) continue;
      pushed[f].push_back(k);
      const size_t d = size_t(nav.foot(f).delay());
      in.still_override[f] = -1;
      if (!zv_labels.empty() && pushed[f].size() > d)
        in.still_override[f] = int8_t(zv_labels[lagged_row(pushed[f], d)] ? 1 : 0);
    }
    const uint32_t applied_before = nav.corrector().counters().applied;
    const PipelineOutput<T> o = nav.step(in);
    for (int f = 0; f < kFootCount; ++f) {
      if (!cfg.foot_present[f]) continue;
      const SampleVerdict v = o.verdict[f];
      if (!accepted(v)) pushed[f].pop_back();
      if (v != SampleVerdict::kAccepted) note_issue(out, f, k, verdict_name(v));
      if (o.numeric_reset[f]) note_issue(out, f, k, "numeric_reset");
    }
    if (o.mag_rejected) note_issue(out, kRightFoot, k, "mag_rejected");
    const size_t right_delay = size_t(nav.foot(kRightFoot).delay());
    const bool right_stance_start = o.foot[kRightFoot].valid && o.foot[kRightFoot].event == StanceEvent::kStanceStart;
    if (right_stance_start && !pushed[kRightFoot].empty())
      seg_start = long(lagged_row(pushed[kRightFoot], right_delay));
    if (o.fit_ran && !pushed[kRightFoot].empty())
      out.fit_log.push_back(fit_record(o.fit, long(lagged_row(pushed[kRightFoot], right_delay)), seg_start,
                                       nav.corrector().counters().applied > applied_before));
    store_outputs(nav, o, pushed, filled, out);
  }
  carry_forward(filled, out);
  collect_counters(nav, out);
}

double heading_of_body_x(const Eigen::Quaterniond& q) {
  const Vector3d x = q * Vector3d::UnitX();
  if (std::hypot(x.x(), x.y()) > 0.2) return std::atan2(x.y(), x.x());
  const Vector3d y = q * Vector3d::UnitY();
  return std::atan2(y.y(), y.x()) - M_PI / 2;
}

double wrap_pi(double a) { return std::atan2(std::sin(a), std::cos(a)); }

// Distance travelled by one foot: horizontal footprint-to-footprint path from
// the truth's stance labels where present, else the per-sample path.
double truth_distance(const rec::FootData& fd, size_t from) {
  double d = 0.0;
  if (fd.has_truth_stance) {
    Vector3d last = fd.gt_pos_m[from];
    for (size_t k = from + 1; k < fd.gt_pos_m.size(); ++k) {
      if (fd.gt_stance[k] && !fd.gt_stance[k - 1]) {
        d += (fd.gt_pos_m[k] - last).head<2>().norm();
        last = fd.gt_pos_m[k];
      }
    }
    d += (fd.gt_pos_m.back() - last).head<2>().norm();
    return d;
  }
  for (size_t k = from + 1; k < fd.gt_pos_m.size(); ++k)
    if (fd.gt_pos_m[k].allFinite() && fd.gt_pos_m[k - 1].allFinite())
      d += (fd.gt_pos_m[k] - fd.gt_pos_m[k - 1]).head<2>().norm();
  return d;
}

// Distance from the estimate's stance footprints (when there is no truth).
double estimated_distance(const FootTrack& tr) {
  double d = 0.0;
  Vector3d last = tr.pos_nav_m[size_t(std::max(0L, tr.align_index))];
  for (size_t k = size_t(std::max(1L, tr.align_index)); k < tr.stance.size(); ++k) {
    if (tr.stance[k] && !tr.stance[k - 1]) {
      d += (tr.pos_nav_m[k] - last).head<2>().norm();
      last = tr.pos_nav_m[k];
    }
  }
  return d;
}

struct ErrorStats {
  double h_end = NAN, h_rmse = NAN, h_mean = NAN, h_max = NAN;
  double v_end = NAN, v_mean_abs = NAN, v_max_abs = NAN, v_rmse = NAN;
  // The end error along the truth's start-to-end direction and across it
  // (+ to the left): stride length against heading. Undefined (NaN) where
  // the truth ends within 1 m of its start (a loop).
  double along_end = NAN, cross_end = NAN;
};

ErrorStats error_stats(const std::vector<Vector3d>& est, const std::vector<Vector3d>& truth, size_t from) {
  ErrorStats s;
  double sh2 = 0, sh = 0, sv = 0, sv2 = 0, mh = 0, mv = 0;
  size_t n = 0, last = from;
  for (size_t k = from; k < est.size(); ++k) {
    if (!truth[k].allFinite()) continue;
    const Vector3d e = est[k] - truth[k];
    const double h = e.head<2>().norm(), v = std::fabs(e.z());
    sh += h; sh2 += h * h; sv += v; sv2 += v * v;
    mh = std::max(mh, h); mv = std::max(mv, v);
    ++n;
    last = k;
  }
  if (n == 0) return s;
  s.h_rmse = std::sqrt(sh2 / double(n));
  s.h_mean = sh / double(n);
  s.h_max = mh;
  s.v_mean_abs = sv / double(n);
  s.v_rmse = std::sqrt(sv2 / double(n));
  s.v_max_abs = mv;
  const Vector3d e = est[last] - truth[last];
  s.h_end = e.head<2>().norm();
  s.v_end = e.z();
  const Eigen::Vector2d travel = (truth[last] - truth[from]).head<2>();
  if (truth[from].allFinite() && travel.norm() >= 1.0) {
    const Eigen::Vector2d u = travel.normalized();
    s.along_end = e.head<2>().dot(u);
    s.cross_end = u.x() * e.y() - u.y() * e.x();
  }
  return s;
}

// PyShoe's alignment (sidecar source_results.metric): both tracks shifted to
// start at 0, the estimate rotated about z so that its first point at least
// 0.8 m from the start points the same way as the truth at that sample.
double pyshoe_rotation(const std::vector<Vector3d>& est, const std::vector<Vector3d>& truth, size_t from) {
  for (size_t k = from; k < est.size(); ++k) {
    const Vector3d de = est[k] - est[from];
    if (de.head<2>().norm() >= 0.8) {
      const Vector3d dt = truth[k] - truth[from];
      return std::atan2(dt.y(), dt.x()) - std::atan2(de.y(), de.x());
    }
  }
  return 0.0;
}

json stats_json(const ErrorStats& s, double distance) {
  json j;
  j["horizontal_end_error_m"] = num_or_null(s.h_end);
  j["horizontal_rmse_m"] = num_or_null(s.h_rmse);
  j["horizontal_mean_error_m"] = num_or_null(s.h_mean);
  j["horizontal_max_error_m"] = num_or_null(s.h_max);
  j["horizontal_end_error_pct"] = num_or_null(distance > 0 ? 100.0 * s.h_end / distance : NAN);
  j["vertical_end_error_m"] = num_or_null(s.v_end);
  j["vertical_mean_abs_error_m"] = num_or_null(s.v_mean_abs);
  j["vertical_max_abs_error_m"] = num_or_null(s.v_max_abs);
  j["vertical_rmse_m"] = num_or_null(s.v_rmse);
  j["along_track_end_error_m"] = num_or_null(s.along_end);
  j["cross_track_end_error_m"] = num_or_null(s.cross_end);
  return j;
}

}  // namespace

namespace {
// What a value `s` does not take must be, for a message.
std::string range_words(const Setting& s) {
  if (s.range_words != nullptr) return std::string("must be ") + s.range_words;
  if (s.kind == SettingKind::kFlag) return "must be 0 or 1";
  char b[128];
  std::snprintf(b, sizeof b, "must be %s in %c%g, %g]", s.kind == SettingKind::kInteger ? "an integer" : "a number",
                s.above_min ? '(' : '[', s.min, s.max);
  return b;
}
}  // namespace

bool is_known_param(const std::string& name) {
  const Setting* s = find_setting(name.c_str());
  return s != nullptr && s->set_by == nullptr;
}

bool check_param(const std::string& name, double value, std::string& error) {
  const Setting* s = find_setting(name.c_str());
  if (s == nullptr) {
    error = "unknown parameter '" + name + "' (magstride-eval --list-settings lists them)";
    return false;
  }
  if (s->set_by != nullptr) {
    error = name + " is not set this way: " + s->set_by + " sets it";
    return false;
  }
  if (!setting_value_ok(*s, value)) {
    char got[48];
    std::snprintf(got, sizeof got, ", got %.17g", value);
    error = name + " " + range_words(*s) + got;
    return false;
  }
  return true;
}

namespace {
// The shortest text that reads back as v.
std::string number_text(double v) {
  char b[32];
  for (int digits = 6; digits <= 17; ++digits) {
    std::snprintf(b, sizeof b, "%.*g", digits, v);
    if (std::strtod(b, nullptr) == v) break;
  }
  return b;
}

std::string default_text(const Setting& s) {
  return s.default_words != nullptr ? std::string(s.default_words) : number_text(s.default_value);
}

// Six digits: a bound needs no more to be read.
std::string range_text(const Setting& s) {
  char b[64];
  std::snprintf(b, sizeof b, "%c%g, %g]", s.above_min ? '(' : '[', s.min, s.max);
  return b;
}

std::string help_text(const Setting& s) {
  std::string h = s.help;
  if (s.set_by != nullptr) h += std::string(" [set by ") + s.set_by + ", not --set]";
  return h;
}

}  // namespace

std::string wrapped(const std::string& text, size_t width, size_t indent) {
  std::string out, line;
  size_t pos = 0;
  while (pos < text.size()) {
    size_t end = text.find(' ', pos);
    if (end == std::string::npos) end = text.size();
    const std::string word = text.substr(pos, end - pos);
    if (!line.empty() && line.size() + 1 + word.size() > width) {
      out += line + "\n" + std::string(indent, ' ');
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
    pos = end + 1;
  }
  return out + line;
}

std::string settings_table_text() {
  size_t w[5] = {4, 4, 7, 5, 5};  // name, unit, default, range, where
  for (int i = 0; i < setting_count(); ++i) {
    const Setting& s = setting_at(i);
    const std::string cells[5] = {s.name, s.unit, default_text(s), range_text(s), setting_scope_name(s.where)};
    for (int c = 0; c < 5; ++c) w[c] = std::max(w[c], cells[c].size());
  }
  auto row = [&](const std::string (&cells)[5], const std::string& help) {
    std::string r;
    for (int c = 0; c < 5; ++c) r += cells[c] + std::string(w[c] + 2 - cells[c].size(), ' ');
    return r + wrapped(help, 64, r.size()) + "\n";
  };
  const std::string head[5] = {"name", "unit", "default", "range", "where"};
  std::string out = row(head, "help");
  for (int i = 0; i < setting_count(); ++i) {
    const Setting& s = setting_at(i);
    const std::string cells[5] = {s.name, *s.unit ? s.unit : "-", default_text(s), range_text(s),
                                  setting_scope_name(s.where)};
    out += row(cells, help_text(s));
  }
  return out;
}

std::string settings_help_text() {
  std::string out;
  int scope = -1;
  for (int i = 0; i < setting_count(); ++i) {
    const Setting& s = setting_at(i);
    if (s.set_by != nullptr) continue;
    if (static_cast<int>(s.where) != scope) {
      scope = static_cast<int>(s.where);
      out += std::string("  ") + setting_scope_name(s.where) + ":\n";
    }
    std::string name = std::string("    ") + s.name;
    name += std::string(name.size() < 30 ? 30 - name.size() : 1, ' ');
    std::string unit = *s.unit ? std::string(" [") + s.unit + "]" : std::string();
    out += name + wrapped(help_text(s) + unit, 48, 30) + "\n";
  }
  return out;
}

PipelineConfig<double> default_config(const EvalOptions& opt, double rate_hz) {
  PipelineConfig<double> cfg = default_pipeline_config(rate_hz, opt.latitude_deg * M_PI / 180.0);
  for (auto& f : cfg.foot) {
    f.detector.kind = opt.detector;
    if (opt.window > 0) f.detector.window = opt.window;
    // ARED's statistic is in (rad/s)^2, AMVD's in (m/s^2)^2; SHOE keeps
    // the table's default.
    if (opt.detector != DetectorKind::kShoe) f.detector.threshold = 0.05;
    if (opt.threshold > 0) f.detector.threshold = opt.threshold;
  }
  bool rocker = true;  // the forefoot lever from the sidecar, a .nav or --set
  for (const auto& [name, value] : opt.params) {
    const Setting* s = find_setting(name.c_str());
    if (s == nullptr) continue;  // refused where it was read (check_param)
    if (name == "rocker") rocker = value != 0.0;
    // Nothing for the evaluation's own: rocker (below), donning_from_truth
    // (evaluate(): it needs the truth).
    set_setting(*s, cfg, value, rate_hz);
  }
  if (!rocker)
    for (auto& f : cfg.foot) f.forefoot_lever_b_m.setZero();
  cfg.relpose.mode = opt.mode;
  return cfg;
}

bool relpose_geometry_from_sidecar(const nlohmann::json& sc, RelPoseConfig<double>& cfg, std::string& error) {
  auto vec = [](const nlohmann::json& j) { return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>()); };
  try {
    const auto& mg = sc.at("magnet");
    const auto& mm = sc.at("magnetometer");
    cfg.magnet_pos_left_body_m = vec(mg.at("position_in_imu_body_m"));
    const Eigen::Vector3d axis = vec(mg.at("axis_in_imu_body")).normalized();
    cfg.C_left_body_from_magnet = quat_from_two_unit_vectors<double>(Eigen::Vector3d::UnitZ(), axis).toRotationMatrix();
    cfg.magnet_moment_Am2 = mg.at("moment_Am2").get<double>();
    cfg.magnetometer_pos_right_body_m = vec(mm.at("position_in_imu_body_m"));
  } catch (const nlohmann::json::exception& e) {
    error = std::string("sidecar lacks the magnet geometry (magnet.position_in_imu_body_m, axis_in_imu_body, "
                        "moment_Am2, magnetometer.position_in_imu_body_m): ") + e.what();
    return false;
  }
  return true;
}

bool boot_params_from_sidecar(const nlohmann::json& sc, std::vector<std::pair<std::string, double>>& params,
                              std::string& error) {
  if (!sc.contains("boot")) return true;
  try {
    const auto& v = sc.at("boot").at("forefoot_in_imu_body_m");
    if (!v.is_array() || v.size() != 3) throw std::runtime_error("not three numbers");
    const char* keys[3] = {"forefoot_lever_x", "forefoot_lever_y", "forefoot_lever_z"};
    for (int i = 0; i < 3; ++i) {
      const double x = v[static_cast<size_t>(i)].get<double>();
      if (!std::isfinite(x) || std::fabs(x) > 0.5) throw std::runtime_error("beyond 0.5 m or not finite");
      params.emplace_back(keys[i], x);
    }
  } catch (const std::exception& e) {
    error = std::string("sidecar boot.forefoot_in_imu_body_m: ") + e.what();
    return false;
  }
  return true;
}

bool recording_params(const rec::Recording& rec, const std::string& nav_dir,
                      std::vector<std::pair<std::string, double>>& params, std::string& nav_path, std::string& error) {
  nav_path.clear();
  if (!rec.has_sidecar) return true;
  const auto& sc = rec.sidecar;
  if (!boot_params_from_sidecar(sc, params, error)) {
    error = rec.path + ": " + error;
    return false;
  }
  if (sc.contains("sensor") && sc["sensor"].is_object() && sc["sensor"].contains("model") &&
      sc["sensor"]["model"].is_string()) {
    std::vector<std::pair<std::string, double>> np;
    if (!find_sensor_params(nav_dir, sc["sensor"]["model"].get<std::string>(), nav_path, np, error)) return false;
    params.insert(params.end(), np.begin(), np.end());
  }
  return true;
}

bool read_zv_labels(const std::string& path, const std::string& column, std::vector<uint8_t>& out,
                    std::string& error) {
  rec::CsvTable t;
  if (!rec::read_csv(path, t, error)) return false;
  const int c = t.col(column);
  if (c < 0) {
    error = path + ":1: no column '" + column + "'";
    return false;
  }
  out.resize(t.rows);
  for (size_t r = 0; r < t.rows; ++r) out[r] = t.at(r, c) > 0.5 ? 1 : 0;
  return true;
}

namespace {
// The line of a .nav that sets `key` (the last one: the value in effect),
// for a message; 0 if none.
int line_of_key(const std::string& path, const std::string& key) {
  std::ifstream in(path);
  std::string line;
  int n = 0, found = 0;
  while (std::getline(in, line)) {
    ++n;
    const auto eq = line.find('=');
    const auto hash = line.find('#');
    if (eq == std::string::npos || (hash != std::string::npos && hash < eq)) continue;
    const auto b = line.find_first_not_of(" \t");
    const auto e = line.find_last_not_of(" \t", eq - 1);
    if (b != std::string::npos && e != std::string::npos && b <= e && line.compare(b, e - b + 1, key) == 0) found = n;
  }
  return found;
}

// One .nav entry checked through the settings table: false with why.
bool nav_entry(const std::string& key, const std::string& text, double& value, std::string& why) {
  char* end = nullptr;
  value = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || *end != '\0' || !std::isfinite(value)) {
    why = "parameter '" + key + "' is not a number: " + text;
    return false;
  }
  return check_param(key, value, why);
}
}  // namespace

bool find_sensor_params(const std::string& dir, const std::string& model, std::string& path,
                        std::vector<std::pair<std::string, double>>& params, std::string& error) {
  path.clear();
  params.clear();
  if (dir.empty() || model.empty()) return true;
  std::error_code ec;
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.path().extension() == ".nav") files.push_back(e.path().string());
  if (ec) {
    error = dir + ": cannot read the sensor parameter folder (" + ec.message() + ")";
    return false;
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    ParamsFile pf;
    if (!pf.load(f, error)) return false;
    if (!pf.has("sensor_match")) {
      error = f + ": no 'sensor_match = TEXT' line";
      return false;
    }
    if (model.find(pf.text("sensor_match")) == std::string::npos) continue;
    for (const auto& [key, text] : pf.values()) {
      if (key == "sensor_match") continue;
      double value = 0;
      std::string why;
      if (!nav_entry(key, text, value, why)) {
        error = f + ": " + why + " (line " + std::to_string(line_of_key(f, key)) + ")";
        return false;
      }
      params.emplace_back(key, value);
    }
    path = f;
    return true;
  }
  return true;
}

namespace {

constexpr const char* kFootName[kFootCount] = {"left", "right"};

// The options as run. Per-sensor parameter set first, the caller's overrides
// after it. The boot's geometry from the sidecar before both (the rocker
// ZUPT's forefoot lever: the boot's design value, not the walk's truth).
bool effective_options(const rec::Recording& rec, const EvalOptions& opt_in, EvalOptions& opt,
                       std::string& sensor_params_path, std::string& error) {
  opt = opt_in;
  std::vector<std::pair<std::string, double>> sp;
  if (!recording_params(rec, opt.sensor_params_dir, sp, sensor_params_path, error)) return false;
  sp.insert(sp.end(), opt.params.begin(), opt.params.end());
  opt.params = sp;
  if (!opt.zv_labels.empty() && opt.zv_labels.size() != rec.rows) {
    error = rec.path + ": " + std::to_string(opt.zv_labels.size()) + " zero-velocity labels for " +
            std::to_string(rec.rows) + " rows";
    return false;
  }
  return true;
}

// The feet's relative pose at the start (both stand still) from the truth, as
// classical navigation is scored with each foot's own truth heading: the
// like-for-like comparison. On the device nothing gives it; the donning guess
// (side by side, parallel) is the default.
bool donning_pose_from_truth(const rec::Recording& rec, PipelineConfig<double>& cfg, std::string& error) {
  const auto& L = rec.feet[0];
  const auto& R = rec.feet[1];
  if (!L.has_truth_att || !R.has_truth_att) {
    error = rec.path + ": donning_from_truth needs both feet's truth poses";
    return false;
  }
  const double hR = heading_of_body_x(R.gt_q_world_from_body[0]);
  const double hL = heading_of_body_x(L.gt_q_world_from_body[0]);
  cfg.relpose.initial_offset_m =
      Eigen::AngleAxisd(-hR, Vector3d::UnitZ()).toRotationMatrix() * (L.gt_pos_m[0] - R.gt_pos_m[0]);
  cfg.relpose.initial_relative_yaw_rad = std::remainder(hL - hR, 2.0 * M_PI);
  // As certain as the right foot's own start (its filter's initial sigmas):
  // the fits' yaw is then shared evenly from the first on. With 5 mm / 5 mrad
  // the first fit's yaw went to the magnet foot alone and its error stayed in
  // the pair's heading (chain body 0.249 m against 0.228 m with these).
  cfg.relpose.initial_pos_sigma_m = cfg.foot[1].noise.init_pos_sigma_m;
  cfg.relpose.initial_yaw_sigma_rad = cfg.foot[1].noise.init_yaw_sigma_rad;
  return true;
}

// The magnet correction's configuration: its geometry from the sidecar, the
// start's relative pose from the truth when donning_from_truth is set.
bool configure_correction(const rec::Recording& rec, const EvalOptions& opt, PipelineConfig<double>& cfg,
                          std::string& error) {
  if (!rec.two_feet || !rec.feet[1].has_mag) {
    error = rec.path + ": the magnet correction needs both feet and the magnetometer (a two-foot recording)";
    return false;
  }
  if (!rec.has_sidecar || !relpose_geometry_from_sidecar(rec.sidecar, cfg.relpose, error)) {
    if (error.empty()) error = rec.path + ": no sidecar with the magnet geometry";
    return false;
  }
  bool donning_from_truth = false;
  for (const auto& kv : opt.params)
    donning_from_truth = donning_from_truth || (kv.first == "donning_from_truth" && kv.second != 0.0);
  return !donning_from_truth || donning_pose_from_truth(rec, cfg, error);
}

// The navigation's configuration for the recording's rate and feet.
bool pipeline_config(const rec::Recording& rec, const EvalOptions& opt, PipelineConfig<double>& cfg,
                     double& rate_hz, std::string& error) {
  const double dt = median_dt_s(rec.time_us);
  if (dt <= 0) {
    error = rec.path + ": timestamps never increase";
    return false;
  }
  rate_hz = 1.0 / dt;
  cfg = default_config(opt, rate_hz);
  for (int f = 0; f < kFootCount; ++f) cfg.foot_present[f] = rec.feet[f].present;
  return opt.mode == CorrectionMode::kClassical || configure_correction(rec, opt, cfg, error);
}

const char* detector_name(DetectorKind d) {
  return d == DetectorKind::kShoe ? "shoe" : d == DetectorKind::kAred ? "ared" : "amvd";
}

const char* mode_name(CorrectionMode m) {
  return m == CorrectionMode::kClassical ? "classical"
         : m == CorrectionMode::kPatent  ? "patent"
         : m == CorrectionMode::kChain   ? "chain" : "fused";
}

json fits_json(const RelPoseCounters& c) {
  return {{"ran", c.fits}, {"applied", c.applied},
          {"rejected_by_fit", c.rejected_fit}, {"rejected_by_gate", c.rejected_gate},
          {"rejected_by_size", c.rejected_size},
          {"step4_ran", c.swing_fits}, {"step4_applied", c.swing_applied},
          {"status", {{"ok", c.by_status[0]}, {"too_few_samples", c.by_status[1]},
                      {"ill_conditioned", c.by_status[2]}, {"not_converged", c.by_status[3]},
                      {"large_residual", c.by_status[4]}, {"prediction_failed", c.by_status[5]}}}};
}

// The screen's and the guard's count per kind, summed over the feet, and per
// foot with the file's line numbers of the first rows.
json bad_samples_json(const rec::Recording& rec, const EvalResult& out) {
  json total = {{"total", 0}};
  for (const char* kind : {"non_finite", "beyond_full_scale", "repeated_time", "time_backwards", "time_jump",
                           "time_rebase", "mag_rejected", "numeric_reset"})
    total[kind] = 0;
  json per_foot = json::object();
  for (int f = 0; f < kFootCount; ++f) {
    if (!out.feet[f].present) continue;
    json fj = json::object();
    for (const auto& [kind, c] : out.issues[f].count) {
      total[kind] = total[kind].get<size_t>() + c;
      total["total"] = total["total"].get<size_t>() + c;
      json lines = json::array();
      for (size_t r : out.issues[f].first_rows.at(kind)) lines.push_back(r < rec.lines.size() ? rec.lines[r] : r + 2);
      fj[kind] = {{"count", c}, {"first_lines", lines}};
    }
    per_foot[kFootName[f]] = fj;
  }
  total["feet"] = per_foot;
  return total;
}

// What was run: the recording, the configuration's choices, what the fits
// and the sample screen did.
json run_json(const rec::Recording& rec, const EvalOptions& opt, const PipelineConfig<double>& cfg,
              const std::string& sensor_params_path, const EvalResult& out) {
  json m;
  m["recording"] = rec.path;
  if (rec.has_sidecar && rec.sidecar.contains("name")) m["name"] = rec.sidecar["name"];
  m["samples"] = rec.rows;
  m["duration_s"] = double(rec.time_us.back() - rec.time_us.front()) * 1e-6;
  m["rate_hz"] = out.rate_hz;
  m["precision"] = opt.use_double ? "double" : "float";
  m["sensor_params"] = sensor_params_path.empty() ? json(nullptr) : json(sensor_params_path);
  // The rocker ZUPT's lever as run (zero: the plain ZUPT); both feet alike.
  const Eigen::Vector3d& lever = cfg.foot[kRightFoot].forefoot_lever_b_m;
  m["forefoot_lever_b_m"] = {lever.x(), lever.y(), lever.z()};
  m["detector"] = detector_name(opt.detector);
  m["mode"] = mode_name(opt.mode);
  if (opt.mode != CorrectionMode::kClassical) m["fits"] = fits_json(out.fits);
  m["counts"] = {{"nan_imu_rows", rec.nan_imu_rows}, {"repeated_rows", rec.repeated_rows},
                 {"zero_dt_rows", rec.zero_dt_rows}, {"negative_dt_rows", rec.negative_dt_rows}};
  m["bad_samples"] = bad_samples_json(rec, out);
  return m;
}

bool truth_is_loop(const rec::Recording& rec) {
  bool loop = false;
  if (rec.has_sidecar && rec.sidecar.contains("ground_truth")) {
    const auto& gt = rec.sidecar["ground_truth"];
    if (gt.contains("loop") && gt["loop"].is_boolean()) loop = gt["loop"].get<bool>();
    if (gt.contains("kind") && gt["kind"].is_string()) {
      const std::string kind = gt["kind"];
      if (kind.find("loop") != std::string::npos) loop = true;
    }
  }
  return loop;
}

// How far a track ends from where it began: scored only where the truth
// walks a loop (null otherwise).
void put_loop_closure(json& j, const Vector3d& start_m, const Vector3d& end_m, bool loop, double distance_m) {
  const Vector3d lc = end_m - start_m;
  j["loop_closure_error_m"] = loop ? num_or_null(lc.head<2>().norm()) : json(nullptr);
  j["loop_closure_error_pct"] =
      loop && distance_m > 0 ? num_or_null(100.0 * lc.head<2>().norm() / distance_m) : json(nullptr);
  j["loop_closure_3d_error_m"] = loop ? num_or_null(lc.norm()) : json(nullptr);
}

json foot_counters_json(const FootTrack& tr) {
  return {{"samples", tr.counters.samples}, {"zero_dt", tr.counters.zero_dt},
          {"negative_dt", tr.counters.negative_dt}, {"zupt_samples", tr.counters.zupts},
          {"gyro_clip_runs_repaired", tr.gyro_clip.runs_repaired},
          {"gyro_clip_runs_passed", tr.gyro_clip.runs_passed},
          {"gyro_clip_samples_raised", tr.gyro_clip.samples_raised},
          {"accel_clip_runs_repaired", tr.accel_clip.runs_repaired},
          {"accel_clip_runs_passed", tr.accel_clip.runs_passed},
          {"accel_clip_samples_raised", tr.accel_clip.samples_raised}};
}

// Shared frame (corrected modes): from the merge on, the left foot's
// navigation frame is the right foot's, anchored at the right foot's truth
// pose at its alignment: the donning-pose assumption is scored. The fits move
// into the truth's frame with it. Returns that frame's heading, rad.
double anchor_shared_frame(const rec::Recording& rec, EvalResult& out) {
  FootTrack& tr = out.feet[kLeftFoot];
  const size_t ar = size_t(out.feet[1].align_index);
  const Vector3d origin_r = rec.feet[1].gt_pos_m[ar];
  const Eigen::Matrix3d Rr =
      Eigen::AngleAxisd(heading_of_body_x(rec.feet[1].gt_q_world_from_body[ar]), Vector3d::UnitZ()).toRotationMatrix();
  for (size_t k = size_t(out.merge_index); k < tr.pos_nav_m.size(); ++k)
    tr.pos_world_m[k] = origin_r + Rr * tr.pos_nav_m[k];
  for (FitRecord& fr : out.fit_log) {
    fr.pivot_m = origin_r + Rr * fr.pivot_m;
    fr.T_c_m = Rr * fr.T_c_m;
    fr.rot_c_rad = Rr * fr.rot_c_rad;
    fr.world = true;
  }
  out.world_from_shared_nav = Rr;
  tr.alignment = "shared frame: the right foot's truth pose at its alignment";
  return heading_of_body_x(rec.feet[1].gt_q_world_from_body[ar]);
}

// Puts foot f's track into its truth's frame (pos_world_m, alignment);
// returns the heading added to the navigation's, rad.
double align_to_truth(const rec::Recording& rec, int f, EvalResult& out) {
  FootTrack& tr = out.feet[f];
  const auto& fd = rec.feet[f];
  const size_t a = size_t(tr.align_index);
  double rot = 0.0;
  const Vector3d origin = fd.gt_pos_m[a];
  if (fd.has_truth_att) {
    tr.alignment = "initial pose from truth (position and heading at alignment)";
    rot = heading_of_body_x(fd.gt_q_world_from_body[a]);
  } else {
    // Position-only truth (PyShoe's Vicon set): its frame pairs with a
    // North-East navigation frame, as the source's own EKF uses (NED), so the
    // horizontal axes of our ENU estimate are swapped (a reflection) before
    // PyShoe's alignment. Measured on 2017-11-22-11-22-03: ARMSE 0.95 m
    // without the swap (a mirror image of the truth), 0.08 m with.
    tr.alignment = "ENU estimate as North-East, start shifted, rotated about z to the truth "
                   "at the first point >= 0.8 m away (PyShoe's rule)";
    for (auto& p : tr.pos_nav_m) std::swap(p.x(), p.y());
    rot = pyshoe_rotation(tr.pos_nav_m, fd.gt_pos_m, a);
  }
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(rot, Vector3d::UnitZ()).toRotationMatrix();
  for (size_t k = 0; k < tr.pos_nav_m.size(); ++k) tr.pos_world_m[k] = origin + Rz * tr.pos_nav_m[k];
  if (f == kLeftFoot && out.merge_index >= 0 && fd.has_truth_att && rec.feet[1].has_truth_att)
    rot = anchor_shared_frame(rec, out);
  return rot;
}

// PyShoe's own metric (ARMSE: horizontal error / sqrt(2), their alignment).
double source_armse_m(const FootTrack& tr, const rec::FootData& fd, size_t a) {
  const double r2 = pyshoe_rotation(tr.pos_nav_m, fd.gt_pos_m, a);
  const Eigen::Matrix3d R2 = Eigen::AngleAxisd(r2, Vector3d::UnitZ()).toRotationMatrix();
  double acc = 0;
  size_t cnt = 0;
  for (size_t k = a; k < tr.pos_nav_m.size(); ++k) {
    const Vector3d e = R2 * (tr.pos_nav_m[k] - tr.pos_nav_m[a]) - (fd.gt_pos_m[k] - fd.gt_pos_m[a]);
    if (!e.allFinite()) continue;
    acc += std::sqrt(0.5 * e.head<2>().squaredNorm());
    ++cnt;
  }
  return cnt ? acc / double(cnt) : NAN;
}

// The error against the truth's positions (and heading, where it has one).
void put_truth_scores(json& fj, const FootTrack& tr, const rec::FootData& fd, size_t a, double rot,
                      double distance_m) {
  fj.update(stats_json(error_stats(tr.pos_world_m, fd.gt_pos_m, a), distance_m));
  if (fd.has_truth_att) {
    const double yaw_true_end = heading_of_body_x(fd.gt_q_world_from_body.back());
    fj["heading_end_error_deg"] = wrap_pi(tr.yaw_nav_rad.back() + rot - yaw_true_end) * 180.0 / M_PI;
  }
  fj["source_armse_m"] = num_or_null(source_armse_m(tr, fd, a));
}

void put_stance_scores(json& fj, const FootTrack& tr, const rec::FootData& fd, size_t a) {
  if (!fd.has_truth_stance) {
    fj["stance_precision"] = nullptr;
    fj["stance_recall"] = nullptr;
    return;
  }
  size_t tp = 0, fp = 0, fn = 0;
  for (size_t k = a; k < tr.stance.size(); ++k) {
    const bool e = tr.stance[k], t = fd.gt_stance[k];
    tp += e && t; fp += e && !t; fn += !e && t;
  }
  fj["stance_precision"] = num_or_null(tp + fp ? double(tp) / double(tp + fp) : NAN);
  fj["stance_recall"] = num_or_null(tp + fn ? double(tp) / double(tp + fn) : NAN);
}

// One foot's scores (its "feet" entry) and the distance it walked, m.
bool score_foot(const rec::Recording& rec, int f, bool loop, EvalResult& out, json& fj, double& distance_m,
                std::string& error) {
  FootTrack& tr = out.feet[f];
  const auto& fd = rec.feet[f];
  if (tr.align_index < 0) {
    error = rec.path + ": the " + std::string(kFootName[f]) + " foot never stood still for the 1 s the alignment needs";
    return false;
  }
  const size_t a = size_t(tr.align_index);
  fj["align_index"] = a;
  fj["counters"] = foot_counters_json(tr);
  tr.pos_world_m = tr.pos_nav_m;
  if (fd.has_truth_pos) {
    const double rot = align_to_truth(rec, f, out);
    distance_m = truth_distance(fd, a);
    put_truth_scores(fj, tr, fd, a, rot, distance_m);
  } else {
    tr.alignment = "none (no truth): navigation frame";
    distance_m = estimated_distance(tr);
    fj.update(stats_json(ErrorStats(), distance_m));
  }
  fj["alignment"] = tr.alignment;
  fj["distance_m"] = num_or_null(distance_m);
  put_loop_closure(fj, tr.pos_nav_m[a], tr.pos_nav_m.back(), loop, distance_m);
  put_stance_scores(fj, tr, fd, a);
  return true;
}

// Relative pose of the feet (left minus right): what the magnet correction
// measures; scored at the end and as a mean over the walk.
void put_relative_pose(json& m, const rec::Recording& rec, const EvalResult& out, size_t from) {
  const auto& L = out.feet[0];
  const auto& R = out.feet[1];
  double acc = 0.0;
  size_t cnt = 0;
  for (size_t k = from; k < L.pos_world_m.size(); ++k) {
    const Vector3d e = (L.pos_world_m[k] - R.pos_world_m[k]) - (rec.feet[0].gt_pos_m[k] - rec.feet[1].gt_pos_m[k]);
    acc += e.norm();
    ++cnt;
  }
  const Vector3d e_end = (L.pos_world_m.back() - R.pos_world_m.back()) -
                         (rec.feet[0].gt_pos_m.back() - rec.feet[1].gt_pos_m.back());
  m["relative_end_error_m"] = e_end.norm();
  m["relative_mean_error_m"] = cnt ? acc / double(cnt) : NAN;
}

// The body (mean of both feet) scored as a foot is, from the later of the
// feet's alignments; the scores without a body track the feet's mean.
void score_body(const rec::Recording& rec, const EvalResult& out, const json& feet, const double distance_m[2],
                size_t from, bool with_truth, bool loop, json& m) {
  m["scored"] = "body (mean of both feet)";
  const auto& L = out.feet[0];
  const auto& R = out.feet[1];
  const size_t n = L.pos_world_m.size();
  std::vector<Vector3d> body_est(n);
  for (size_t k = 0; k < n; ++k) body_est[k] = 0.5 * (L.pos_world_m[k] + R.pos_world_m[k]);
  const double distance = 0.5 * (distance_m[0] + distance_m[1]);
  m["distance_m"] = num_or_null(distance);
  if (with_truth) {
    std::vector<Vector3d> body_truth(n);
    for (size_t k = 0; k < n; ++k) body_truth[k] = 0.5 * (rec.feet[0].gt_pos_m[k] + rec.feet[1].gt_pos_m[k]);
    m.update(stats_json(error_stats(body_est, body_truth, from), distance));
    put_relative_pose(m, rec, out, from);
  } else {
    m.update(stats_json(ErrorStats(), distance));
  }
  put_loop_closure(m, body_est[from], body_est.back(), loop, distance);
  for (const char* k : {"stance_precision", "stance_recall", "heading_end_error_deg", "source_armse_m"}) {
    const json& a = feet["left"], &b = feet["right"];
    if (a.contains(k) && b.contains(k) && a[k].is_number() && b[k].is_number())
      m[k] = 0.5 * (a[k].get<double>() + b[k].get<double>());
    else
      m[k] = nullptr;
  }
}

// Scores every foot present ("feet") and the top-level keys: the body where
// both feet are present, else the one foot's.
bool score_tracks(const rec::Recording& rec, EvalResult& out, json& m, std::string& error) {
  static const char* kTopKeys[] = {"distance_m", "horizontal_end_error_m", "horizontal_rmse_m",
                                   "horizontal_mean_error_m", "horizontal_max_error_m",
                                   "horizontal_end_error_pct", "vertical_end_error_m",
                                   "vertical_mean_abs_error_m", "vertical_max_abs_error_m",
                                   "vertical_rmse_m", "loop_closure_error_m", "loop_closure_error_pct",
                                   "loop_closure_3d_error_m", "stance_precision", "stance_recall",
                                   "heading_end_error_deg", "source_armse_m", "along_track_end_error_m",
                                   "cross_track_end_error_m"};
  const bool loop = truth_is_loop(rec);
  json feet = json::object();
  double distance_m[kFootCount] = {NAN, NAN};
  size_t body_from = 0;
  bool body_truth_ok = rec.two_feet;
  int present = 0;
  for (int f = 0; f < kFootCount; ++f) {
    if (!out.feet[f].present) continue;
    json fj;
    if (!score_foot(rec, f, loop, out, fj, distance_m[present], error)) return false;
    ++present;
    body_truth_ok = body_truth_ok && rec.feet[f].has_truth_pos;
    body_from = std::max(body_from, size_t(out.feet[f].align_index));
    feet[kFootName[f]] = fj;
  }
  m["feet"] = feet;
  if (present == 1) {
    const json& only = feet.begin().value();
    for (const char* k : kTopKeys) m[k] = only.contains(k) ? only[k] : json(nullptr);
    m["scored"] = feet.begin().key() + " foot";
  } else {
    score_body(rec, out, feet, distance_m, body_from, body_truth_ok, loop, m);
  }
  return true;
}

}  // namespace

bool evaluate(const rec::Recording& rec, const EvalOptions& opt_in, EvalResult& out, std::string& error) {
  out = EvalResult();
  EvalOptions opt;
  std::string sensor_params_path;
  if (!effective_options(rec, opt_in, opt, sensor_params_path, error)) return false;
  PipelineConfig<double> cfg;
  if (!pipeline_config(rec, opt, cfg, out.rate_hz, error)) return false;
  if (opt.use_double) {
    run_navigation<double>(rec, cfg, opt.zv_labels, out);
  } else {
    run_navigation<float>(rec, cfg, opt.zv_labels, out);
  }
  json m = run_json(rec, opt, cfg, sensor_params_path, out);
  if (!score_tracks(rec, out, m, error)) return false;
  if (opt.mode != CorrectionMode::kClassical) put_fit_truth_scores(rec, out, cfg.relpose, m);
  put_motion_figures(rec, out, read_truth_motion(rec), m);
  m["source_best_armse_m"] = nullptr;
  if (rec.has_sidecar && rec.sidecar.contains("source_results")) {
    const auto& sr = rec.sidecar["source_results"];
    if (sr.contains("best_error") && sr["best_error"].is_number()) m["source_best_armse_m"] = sr["best_error"];
  }
  out.metrics = m;
  return true;
}

namespace {

// A CSV of t_s and, for each foot present, `columns` (name, decimals) with
// the foot's prefix; fill(foot_track, row_index, out) writes the foot's
// values for a row, in that order.
template <typename Fill>
bool write_per_foot_csv(const rec::Recording& rec, const EvalResult& res, const std::string& path,
                        const std::vector<std::pair<const char*, int>>& columns, Fill fill, std::string& error) {
  std::vector<std::string> names = {"t_s"};
  std::vector<int> dec = {6};
  const char* pre[2] = {"l_", "r_"};
  for (int f = 0; f < kFootCount; ++f) {
    if (!res.feet[f].present) continue;
    for (const auto& c : columns) {
      names.push_back(std::string(pre[f]) + c.first);
      dec.push_back(c.second);
    }
  }
  rec::CsvWriter w;
  if (!w.open(path, names, dec, error)) return false;
  std::vector<double> row(names.size());
  for (size_t k = 0; k < rec.rows; ++k) {
    row[0] = double(rec.time_us[k]) * 1e-6;
    double* out = row.data() + 1;
    for (int f = 0; f < kFootCount; ++f) {
      if (!res.feet[f].present) continue;
      fill(res.feet[f], k, out);
      out += columns.size();
    }
    w.row(row.data());
  }
  return w.close(error);
}

}  // namespace

bool write_track_csv(const rec::Recording& rec, const EvalResult& res, const std::string& path,
                     std::string& error) {
  const auto fill = [](const FootTrack& tr, size_t k, double* out) {
    for (int i = 0; i < 3; ++i) out[i] = tr.pos_world_m[k](i);
    out[3] = tr.stance[k];
  };
  return write_per_foot_csv(rec, res, path, {{"x_m", 4}, {"y_m", 4}, {"z_m", 4}, {"stance", 0}}, fill, error);
}

bool write_zv_trace_csv(const rec::Recording& rec, const EvalResult& res, const std::string& path,
                        std::string& error) {
  // Rows no output is about (the look-ahead, a dropped sample) and a window
  // still filling (an infinite statistic) are nan; a statistic of 0 is -inf.
  const auto log10_or_nan = [](double v) { return v >= 0 && std::isfinite(v) ? std::log10(v) : std::nan(""); };
  const auto fill = [&log10_or_nan](const FootTrack& tr, size_t k, double* out) {
    out[0] = log10_or_nan(tr.zv_statistic[k]);
    out[1] = log10_or_nan(tr.zv_threshold[k]);
    out[2] = tr.still[k];
    out[3] = tr.stance[k];
  };
  return write_per_foot_csv(rec, res, path,
                            {{"log10_statistic", 4}, {"log10_threshold", 4}, {"still", 0}, {"stance", 0}}, fill,
                            error);
}

bool write_fits_csv(const rec::Recording& rec, const EvalResult& res, const std::string& path, std::string& error) {
  rec::CsvWriter w;
  if (!w.open(path, {"t_s", "segment_start_s", "status", "applied", "world", "pivot_x_m", "pivot_y_m", "pivot_z_m",
                     "tc_x_m", "tc_y_m", "tc_z_m", "rot_x_rad", "rot_y_rad", "rot_z_rad", "kind", "rms_uT", "used"},
              {6, 6, 0, 0, 0, 5, 5, 5, 5, 5, 5, 6, 6, 6, 0, 3, 0}, error))
    return false;
  for (const FitRecord& fr : res.fit_log) {
    const double t = double(rec.time_us[size_t(fr.index)]) * 1e-6;
    const double ts = fr.segment_start >= 0 ? double(rec.time_us[size_t(fr.segment_start)]) * 1e-6 : t;
    const double row[17] = {t, ts, double(fr.status), fr.applied ? 1.0 : 0.0, fr.world ? 1.0 : 0.0,
                            fr.pivot_m.x(), fr.pivot_m.y(), fr.pivot_m.z(), fr.T_c_m.x(), fr.T_c_m.y(), fr.T_c_m.z(),
                            fr.rot_c_rad.x(), fr.rot_c_rad.y(), fr.rot_c_rad.z(), double(fr.kind), fr.rms_uT,
                            double(fr.used)};
    w.row(row);
  }
  return w.close(error);
}

namespace {

// Debian's interpreter, where scripts/install-deps puts python3-matplotlib:
// a python3 first on PATH (a pyenv, a venv) usually lacks it.
constexpr char kPlotPython[] = "/usr/bin/python3";
constexpr char kPlotScript[] = MAGSTRIDE_SOURCE_DIR "/tools/plots/track.py";
// tools/plots/track.py's exit status for "matplotlib cannot be imported"
// (it has said what to install).
constexpr int kPlotNoMatplotlib = 4;

// The truth positions in the simulator's column names (t_s, {l,r}_gt_{x,y,z}_m)
// for the feet that have them; `written` false when none has.
bool write_truth_csv(const rec::Recording& rec, const std::string& path, bool& written, std::string& error) {
  written = false;
  std::vector<std::string> names = {"t_s"};
  std::vector<int> decimals = {6};
  const char* prefix[kFootCount] = {"l_gt_", "r_gt_"};
  for (int f = 0; f < kFootCount; ++f) {
    if (!rec.feet[f].present || !rec.feet[f].has_truth_pos) continue;
    for (const char* c : {"x_m", "y_m", "z_m"}) {
      names.push_back(std::string(prefix[f]) + c);
      decimals.push_back(4);
    }
  }
  if (names.size() == 1) return true;
  rec::CsvWriter w;
  if (!w.open(path, names, decimals, error)) return false;
  std::vector<double> row(names.size());
  for (size_t k = 0; k < rec.rows; ++k) {
    size_t c = 0;
    row[c++] = double(rec.time_us[k]) * 1e-6;
    for (int f = 0; f < kFootCount; ++f) {
      if (!rec.feet[f].present || !rec.feet[f].has_truth_pos) continue;
      for (int i = 0; i < 3; ++i) row[c++] = rec.feet[f].gt_pos_m[k](i);
    }
    w.row(row.data());
  }
  written = true;
  return w.close(error);
}

// The program's exit status, or -1 when it could not be started (errno in
// spawn_error).
int run_program(const std::vector<std::string>& args, int& spawn_error) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = 0;
  if (const int e = posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ); e != 0) {
    spawn_error = e;
    return -1;
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) {
      spawn_error = errno;
      return -1;
    }
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

// A temporary directory that goes whatever happens after it was made.
struct TempDir {
  std::string path;
  ~TempDir() {
    std::error_code ec;
    if (!path.empty()) std::filesystem::remove_all(path, ec);
  }
};

std::string plot_title(const rec::Recording& rec, const EvalResult& res) {
  std::string name = std::filesystem::path(rec.path).filename().string();
  if (res.metrics.contains("name") && res.metrics["name"].is_string()) name = res.metrics["name"];
  const std::string mode = res.metrics.value("mode", std::string());
  return mode.empty() ? name : name + " (" + mode + ")";
}

}  // namespace

// Drawn by tools/plots/track.py (matplotlib) from the --track CSV and the
// truth, both written to a temporary directory for it.
bool write_plot(const rec::Recording& rec, const EvalResult& res, const std::string& path,
                    std::string& error) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext != ".svg" && ext != ".png" && ext != ".pdf") {
    error = path + ": the plot's format comes from the extension: .svg, .png or .pdf";
    return false;
  }
  TempDir temp;
  const char* tmp_env = std::getenv("TMPDIR");
  std::string templ = std::string(tmp_env && *tmp_env ? tmp_env : "/tmp") + "/magstride-plot-XXXXXX";
  if (!mkdtemp(templ.data())) {
    error = templ + ": cannot make a temporary directory: " + std::strerror(errno);
    return false;
  }
  temp.path = templ;
  const std::string track = temp.path + "/track.csv", truth = temp.path + "/truth.csv";
  bool has_truth = false;
  if (!write_track_csv(rec, res, track, error) || !write_truth_csv(rec, truth, has_truth, error)) return false;
  const char* python_env = std::getenv("MAGSTRIDE_PYTHON");
  const std::string python = python_env && *python_env ? python_env : kPlotPython;
  std::vector<std::string> args = {python, kPlotScript, "--track", track, "--out", path,
                                   "--title", plot_title(rec, res)};
  if (has_truth) args.insert(args.end(), {"--truth", truth});
  int spawn_error = 0;
  const int rc = run_program(args, spawn_error);
  if (rc == 0) return true;
  if (rc == kPlotNoMatplotlib)
    error = path + ": not drawn: " + python +
            " lacks matplotlib: install python3-matplotlib (scripts/install-deps), or set MAGSTRIDE_PYTHON to a "
            "python that has it";
  else if (rc < 0)
    error = path + ": not drawn: cannot run " + python + " (" + std::strerror(spawn_error) +
            "): install Debian's python3 and python3-matplotlib (scripts/install-deps), or set MAGSTRIDE_PYTHON";
  else
    error = path + ": not drawn: " + python + " " + kPlotScript + " failed (exit status " + std::to_string(rc) + ")";
  return false;
}

}  // namespace magstride::eval
