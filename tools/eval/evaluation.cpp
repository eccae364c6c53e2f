#include "tools/eval/evaluation.h"

#include "tools/sim/params_file.h"

#include <algorithm>
#include <filesystem>
#include <cmath>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "common/nav/earth.h"
#include "common/pipeline/pipeline_defaults.h"
#include "tools/sim/params_file.h"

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
void run_navigation(const rec::Recording& rec, const PipelineConfig<double>& cfg_d,
                    const std::vector<uint8_t>& zv_labels, EvalResult& out) {
  PipelineConfig<T> cfg = cast_config<T>(cfg_d);
  long seg_start = -1;
  NavPipeline<T> nav(cfg);
  const size_t n = rec.rows;
  for (int f = 0; f < kFootCount; ++f) {
    auto& tr = out.feet[f];
    tr.present = cfg.foot_present[f];
    if (!tr.present) continue;
    tr.pos_nav_m.assign(n, Vector3d::Zero());
    tr.yaw_nav_rad.assign(n, 0.0);
    tr.stance.assign(n, 0);
    tr.still.assign(n, 0);
  }
  // Outputs lag the inputs by the navigator's delay (FootNavigator::delay:
  // the detector's look-ahead, the clip repair's when on);
  // each output is stored at the index of the sample it is about, and rows no
  // output covered (samples the screen dropped, the last look-ahead) carry
  // the previous estimate forward.
  std::vector<size_t> pushed[kFootCount];
  std::vector<uint8_t> filled[kFootCount];
  for (int f = 0; f < kFootCount; ++f) filled[f].assign(n, 0);
  PipelineInput<T> in;
  for (size_t k = 0; k < n; ++k) {
    in.time_us = rec.time_us[k];
    for (int f = 0; f < kFootCount; ++f) {
      if (!cfg.foot_present[f]) continue;
      in.imu[f].time_us = rec.time_us[k];
      in.imu[f].accel_b_mps2 = rec.feet[f].accel_mps2[k].template cast<T>();
      in.imu[f].gyro_b_radps = rec.feet[f].gyro_radps[k].template cast<T>();
    }
    // A missing magnetometer sample is `nan` in the format: no reading, not
    // a bad one. A present one goes through the pipeline's screen.
    in.mag_valid = rec.feet[1].has_mag && !rec.feet[1].mag_uT[k].hasNaN();
    if (in.mag_valid) in.mag_uT = rec.feet[1].mag_uT[k].template cast<T>();
    in.mag_age_us = in.mag_valid ? rec::mag_age_us(rec, k) : 0;
    // Every row goes to the pipeline, whose sample screen decides (one rule
    // for every input); a row it drops is taken back out of `pushed`.
    for (int f = 0; f < kFootCount; ++f) {
      if (!cfg.foot_present[f]) continue;
      pushed[f].push_back(k);
      const size_t d = size_t(nav.foot(f).delay());
      in.still_override[f] = -1;
      if (!zv_labels.empty() && pushed[f].size() > d)
        in.still_override[f] = int8_t(zv_labels[pushed[f][pushed[f].size() - 1 - d]] ? 1 : 0);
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
    if (o.foot[kRightFoot].valid && o.foot[kRightFoot].event == StanceEvent::kStanceStart && !pushed[kRightFoot].empty())
      seg_start = long(pushed[kRightFoot][pushed[kRightFoot].size() - 1 - size_t(nav.foot(kRightFoot).delay())]);
    if (o.fit_ran && !pushed[kRightFoot].empty()) {
      FitRecord fr;
      fr.index = long(pushed[kRightFoot][pushed[kRightFoot].size() - 1 - size_t(nav.foot(kRightFoot).delay())]);
      fr.segment_start = seg_start;
      fr.status = int(o.fit.status);
      fr.applied = nav.corrector().counters().applied > applied_before;
      fr.T_c_m = o.fit.T_c_m.template cast<double>();
      fr.rot_c_rad = o.fit.rot_c_rad.template cast<double>();
      fr.pivot_m = o.fit.pivot_n_m.template cast<double>();
      fr.kind = int(o.fit.kind);
      fr.rms_uT = double(o.fit.rms_uT);
      fr.used = o.fit.used_samples;
      out.fit_log.push_back(fr);
    }
    for (int f = 0; f < kFootCount; ++f) {
      if (!cfg.foot_present[f]) continue;
      const auto& fo = o.foot[f];
      if (!fo.valid) continue;
      const size_t d = size_t(nav.foot(f).delay());
      const size_t idx = pushed[f][pushed[f].size() - 1 - d];
      auto& tr = out.feet[f];
      tr.pos_nav_m[idx] = fo.state.pos_n_m.template cast<double>();
      const Eigen::Matrix3d C = fo.state.q_nav_from_body.template cast<double>().toRotationMatrix();
      tr.yaw_nav_rad[idx] = std::atan2(C(1, 0), C(0, 0));
      tr.stance[idx] = fo.in_stance ? 1 : 0;
      tr.still[idx] = fo.still ? 1 : 0;
      filled[f][idx] = 1;
      if (fo.aligned && tr.align_index < 0) tr.align_index = long(idx);
      if (f == kRightFoot && out.merge_index < 0 && nav.corrector().merged()) out.merge_index = long(idx);
    }
  }
  out.fits = nav.corrector().counters();
  for (int f = 0; f < kFootCount; ++f) {
    if (!cfg.foot_present[f]) continue;
    auto& tr = out.feet[f];
    for (size_t k = 1; k < n; ++k) {
      if (filled[f][k]) continue;
      tr.pos_nav_m[k] = tr.pos_nav_m[k - 1];
      tr.yaw_nav_rad[k] = tr.yaw_nav_rad[k - 1];
      tr.stance[k] = tr.stance[k - 1];
      tr.still[k] = tr.still[k - 1];
    }
  }
  for (int f = 0; f < kFootCount; ++f)
    if (cfg.foot_present[f]) {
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
// Every tunable the evaluation exposes, with where it lands in the config.
double* param_slot(FootNavConfig<double>& f, const std::string& name) {
  auto& n = f.noise;
  if (name == "accel_noise") return &n.accel_noise_mps2_rthz;
  if (name == "gyro_noise") return &n.gyro_noise_radps_rthz;
  if (name == "accel_bias_rw") return &n.accel_bias_rw_mps3_rthz;
  if (name == "gyro_bias_rw") return &n.gyro_bias_rw_radps2_rthz;
  if (name == "zupt_sigma") return &n.zupt_sigma_mps;
  if (name == "zaru_sigma") return &n.zaru_sigma_radps;
  if (name == "init_tilt_sigma") return &n.init_tilt_sigma_rad;
  if (name == "init_accel_bias_sigma") return &n.init_accel_bias_sigma_mps2;
  if (name == "init_gyro_bias_sigma") return &n.init_gyro_bias_sigma_radps;
  if (name == "sigma_accel") return &f.detector.sigma_accel_mps2;
  if (name == "sigma_gyro") return &f.detector.sigma_gyro_radps;
  if (name == "align_gyro_sd_max") return &f.align_gyro_sd_max_radps;
  if (name == "adapt_margin") return &f.detector.adapt_margin;
  if (name == "adapt_max") return &f.detector.adapt_max_threshold;
  if (name == "forefoot_lever_x") return &f.forefoot_lever_b_m.x();
  if (name == "forefoot_lever_y") return &f.forefoot_lever_b_m.y();
  if (name == "forefoot_lever_z") return &f.forefoot_lever_b_m.z();
  if (name == "rocker_flat_rate") return &f.rocker_flat_rate_radps;
  if (name == "gyro_clip") return &f.clip.gyro_radps;
  if (name == "accel_clip_x") return &f.clip.accel_mps2.x();
  if (name == "accel_clip_y") return &f.clip.accel_mps2.y();
  if (name == "accel_clip_z") return &f.clip.accel_mps2.z();
  return nullptr;
}
}  // namespace

const std::vector<std::string>& param_names() {
  static const std::vector<std::string> names = {
      "accel_noise", "gyro_noise", "accel_bias_rw", "gyro_bias_rw", "zupt_sigma", "zaru_sigma",
      "init_tilt_sigma", "init_accel_bias_sigma", "init_gyro_bias_sigma", "sigma_accel",
      "sigma_gyro", "min_stance_s", "zaru", "centered", "fit_delay_samples", "search_delay_factor", "fit_variant",
      "align_gyro_sd_max", "align_s", "gravity", "adaptive", "adapt_margin", "adapt_max", "adapt_block_s", "adapt_blocks", "window_s", "fast_window_s",
      "step4", "both_feet", "patent_step4_yaw", "share_heading", "track_yaw", "still_ambient_turns", "donning_from_truth",
      "forefoot_lever_x", "forefoot_lever_y", "forefoot_lever_z", "rocker", "rocker_flat_rate", "gyro_clip",
      "gyro_clip_max_run_s", "accel_clip_x", "accel_clip_y", "accel_clip_z", "accel_full_scale",
      "gyro_full_scale", "mag_full_scale", "max_step_s"};
  return names;
}

bool is_known_param(const std::string& name) {
  for (const auto& n : param_names())
    if (n == name) return true;
  return false;
}

bool param_value_ok(const std::string& name, double value, std::string& why) {
  if (name == "gyro_clip" && !(value >= 0)) {
    why = "must be 0 (off) or a positive rate";
    return false;
  }
  if (name.rfind("accel_clip_", 0) == 0 && !(value >= 0)) {
    why = "must be 0 (off) or a positive specific force";
    return false;
  }
  if ((name == "gyro_clip_max_run_s" || name.find("full_scale") != std::string::npos || name == "max_step_s") &&
      !(value > 0)) {
    why = "must be positive";
    return false;
  }
  return true;
}

PipelineConfig<double> default_config(const EvalOptions& opt, double rate_hz) {
  PipelineConfig<double> cfg = default_pipeline_config(rate_hz, opt.latitude_deg * M_PI / 180.0);
  for (auto& f : cfg.foot) {
    f.detector.kind = opt.detector;
    if (opt.window > 0) f.detector.window = opt.window;
    switch (opt.detector) {
      case DetectorKind::kShoe: break;  // default_pipeline_config's
      case DetectorKind::kAred: f.detector.threshold = 0.05; break;   // (rad/s)^2
      case DetectorKind::kAmvd: f.detector.threshold = 0.05; break;   // (m/s^2)^2
    }
    if (opt.threshold > 0) f.detector.threshold = opt.threshold;
    bool rocker = true;  // the forefoot lever from the sidecar, a .nav or --set
    for (const auto& [name, value] : opt.params) {
      if (name == "min_stance_s") {
        f.stance.min_stance_us = int64_t(std::llround(value * 1e6));
      } else if (name == "gravity") {
        f.strapdown.gravity_mps2 = value;
        f.detector.gravity_mps2 = value;
      } else if (name == "align_s") {
        f.align_us = int64_t(std::llround(value * 1e6));
      } else if (name == "adaptive") {
        f.detector.adaptive = value != 0.0;
      } else if (name == "adapt_block_s") {
        f.detector.adapt_block_us = int64_t(std::llround(value * 1e6));
      } else if (name == "window_s") {
        f.detector.window = detector_window_samples(value, rate_hz);
      } else if (name == "fast_window_s") {
        const long w = std::lround(value * rate_hz);
        f.detector.fast_window = value <= 0.0 ? 0 : static_cast<int>(w > 31 ? 31 : w);
      } else if (name == "adapt_blocks") {
        f.detector.adapt_blocks = static_cast<int>(value);
      } else if (name == "zaru") {
        f.zero_rate_update = value != 0.0;
      } else if (name == "centered") {
        f.detector_centered = value != 0.0;
      } else if (name == "fit_delay_samples") {
        cfg.relpose.apply_delay_samples = static_cast<int>(value);
      } else if (name == "search_delay_factor") {
        cfg.relpose.search_delay_factor = static_cast<int>(value);
      } else if (name == "patent_step4_yaw") {
        cfg.relpose.patent_step4_yaw = value != 0.0;
      } else if (name == "track_yaw") {
        cfg.relpose.fit.track_turns_about_vertical = value != 0.0;
      } else if (name == "still_ambient_turns") {
        cfg.relpose.fit.still_sensor_turns = value != 0.0;
      } else if (name == "donning_from_truth") {
        // Applied in evaluate(): it needs the recording's truth.
      } else if (name == "share_heading") {
        cfg.relpose.patent_share_heading = value != 0.0;
      } else if (name == "both_feet") {
        cfg.relpose.fused_both_feet = value != 0.0;
      } else if (name == "step4") {
        cfg.relpose.sensor_swing_fits = value != 0.0;
      } else if (name == "fit_variant") {
        cfg.relpose.fit.variant = value != 0.0 ? FitVariant::kGeomagneticResidual : FitVariant::kFieldMatching;
      } else if (name == "gyro_clip_max_run_s") {
        f.clip.max_run = clip_run_samples(value, rate_hz);
      } else if (name == "accel_full_scale") {
        for (auto& sc : cfg.screen) sc.accel_full_scale_mps2 = value;
      } else if (name == "gyro_full_scale") {
        for (auto& sc : cfg.screen) sc.gyro_full_scale_radps = value;
      } else if (name == "mag_full_scale") {
        for (auto& sc : cfg.screen) sc.mag_full_scale_uT = value;
      } else if (name == "max_step_s") {
        for (auto& sc : cfg.screen) sc.max_step_us = int64_t(std::llround(value * 1e6));
      } else if (name == "rocker") {
        rocker = value != 0.0;
      } else if (double* slot = param_slot(f, name)) {
        *slot = value;
      }
    }
    if (!rocker) f.forefoot_lever_b_m.setZero();
  }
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
    sim::ParamsFile pf;
    if (!pf.load(f, error)) return false;
    if (!pf.has("sensor_match")) {
      error = f + ": no 'sensor_match = TEXT' line";
      return false;
    }
    if (model.find(pf.text("sensor_match")) == std::string::npos) continue;
    for (const auto& kv : pf.values()) {
      const std::string& k = kv.first;
      if (k == "sensor_match") continue;
      if (!is_known_param(k)) {
        error = f + ": unknown parameter '" + k + "' (magstride-eval --help lists them)";
        return false;
      }
      double value;
      try {
        value = pf.number(k);  // its error names the file, the key and the value
      } catch (const std::exception& e) {
        error = e.what();
        return false;
      }
      std::string why;
      if (!param_value_ok(k, value, why)) {
        error = f + ": " + k + " " + why;
        return false;
      }
      params.emplace_back(k, value);
    }
    path = f;
    return true;
  }
  return true;
}

bool evaluate(const rec::Recording& rec, const EvalOptions& opt_in, EvalResult& out, std::string& error) {
  out = EvalResult();
  // Per-sensor parameter set first, the caller's overrides after it.
  // The boot's geometry from the sidecar before both (the rocker ZUPT's
  // forefoot lever: the boot's design value, not the walk's truth).
  EvalOptions opt = opt_in;
  std::string sensor_params_path;
  std::vector<std::pair<std::string, double>> sp;
  if (!recording_params(rec, opt.sensor_params_dir, sp, sensor_params_path, error)) return false;
  sp.insert(sp.end(), opt.params.begin(), opt.params.end());
  opt.params = sp;
  if (!opt.zv_labels.empty() && opt.zv_labels.size() != rec.rows) {
    error = rec.path + ": " + std::to_string(opt.zv_labels.size()) + " zero-velocity labels for " +
            std::to_string(rec.rows) + " rows";
    return false;
  }
  const double dt = median_dt_s(rec.time_us);
  if (dt <= 0) {
    error = rec.path + ": timestamps never increase";
    return false;
  }
  out.rate_hz = 1.0 / dt;
  PipelineConfig<double> cfg = default_config(opt, out.rate_hz);
  for (int f = 0; f < kFootCount; ++f) cfg.foot_present[f] = rec.feet[f].present;
  if (opt.mode != CorrectionMode::kClassical) {
    if (!rec.two_feet || !rec.feet[1].has_mag) {
      error = rec.path + ": the magnet correction needs both feet and the magnetometer (a two-foot recording)";
      return false;
    }
    if (!rec.has_sidecar || !relpose_geometry_from_sidecar(rec.sidecar, cfg.relpose, error)) {
      if (error.empty()) error = rec.path + ": no sidecar with the magnet geometry";
      return false;
    }
    bool donning_from_truth = false;
    for (const auto& kv : opt.params) donning_from_truth = donning_from_truth || (kv.first == "donning_from_truth" && kv.second != 0.0);
    if (donning_from_truth) {
      // The feet's relative pose at the start (both stand still) from the
      // truth, as classical navigation is scored with each foot's own truth
      // heading: the like-for-like comparison. On the device nothing gives
      // it; the donning guess (side by side, parallel) is the default.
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
      // As certain as the right foot's own start (its filter's initial
      // sigmas): the fits' yaw is then shared evenly from the first on. With
      // 5 mm / 5 mrad the first fit's yaw went to the magnet foot alone and
      // its error stayed in the pair's heading (chain body 0.249 m against
      // 0.228 m with these).
      cfg.relpose.initial_pos_sigma_m = cfg.foot[1].noise.init_pos_sigma_m;
      cfg.relpose.initial_yaw_sigma_rad = cfg.foot[1].noise.init_yaw_sigma_rad;
    }
  }
  if (opt.use_double) {
    run_navigation<double>(rec, cfg, opt.zv_labels, out);
  } else {
    run_navigation<float>(rec, cfg, opt.zv_labels, out);
  }

  json m;
  m["recording"] = rec.path;
  if (rec.has_sidecar && rec.sidecar.contains("name")) m["name"] = rec.sidecar["name"];
  m["samples"] = rec.rows;
  m["duration_s"] = double(rec.time_us.back() - rec.time_us.front()) * 1e-6;
  m["rate_hz"] = out.rate_hz;
  m["precision"] = opt.use_double ? "double" : "float";
  m["sensor_params"] = sensor_params_path.empty() ? json(nullptr) : json(sensor_params_path);
  {
    // The rocker ZUPT's lever as run (zero: the plain ZUPT); both feet alike.
    const Eigen::Vector3d& L = cfg.foot[kRightFoot].forefoot_lever_b_m;
    m["forefoot_lever_b_m"] = {L.x(), L.y(), L.z()};
  }
  m["detector"] = opt.detector == DetectorKind::kShoe ? "shoe" : opt.detector == DetectorKind::kAred ? "ared" : "amvd";
  m["mode"] = opt.mode == CorrectionMode::kClassical ? "classical"
              : opt.mode == CorrectionMode::kPatent  ? "patent"
              : opt.mode == CorrectionMode::kChain   ? "chain" : "fused";
  if (opt.mode != CorrectionMode::kClassical)
    m["fits"] = {{"ran", out.fits.fits}, {"applied", out.fits.applied},
                 {"rejected_by_fit", out.fits.rejected_fit}, {"rejected_by_gate", out.fits.rejected_gate},
                 {"rejected_by_size", out.fits.rejected_size},
                 {"step4_ran", out.fits.swing_fits}, {"step4_applied", out.fits.swing_applied},
                 {"status", {{"ok", out.fits.by_status[0]}, {"too_few_samples", out.fits.by_status[1]},
                             {"ill_conditioned", out.fits.by_status[2]}, {"not_converged", out.fits.by_status[3]},
                             {"large_residual", out.fits.by_status[4]}}}};
  m["counts"] = {{"nan_imu_rows", rec.nan_imu_rows}, {"repeated_rows", rec.repeated_rows},
                 {"zero_dt_rows", rec.zero_dt_rows}, {"negative_dt_rows", rec.negative_dt_rows}};
  {
    // The screen's and the guard's count per kind, summed over the feet, and
    // per foot with the file's line numbers of the first rows.
    json total = {{"total", 0}};
    for (const char* kind : {"non_finite", "beyond_full_scale", "repeated_time", "time_backwards", "time_jump",
                             "time_rebase", "mag_rejected", "numeric_reset"})
      total[kind] = 0;
    json per_foot = json::object();
    const char* names[2] = {"left", "right"};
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
      per_foot[names[f]] = fj;
    }
    total["feet"] = per_foot;
    m["bad_samples"] = total;
  }

  bool loop = false;
  if (rec.has_sidecar && rec.sidecar.contains("ground_truth")) {
    const auto& gt = rec.sidecar["ground_truth"];
    if (gt.contains("loop") && gt["loop"].is_boolean()) loop = gt["loop"].get<bool>();
    if (gt.contains("kind") && gt["kind"].is_string()) {
      const std::string kind = gt["kind"];
      if (kind.find("loop") != std::string::npos) loop = true;
    }
  }

  const char* foot_name[2] = {"left", "right"};
  json feet = json::object();
  std::vector<double> dists;
  std::vector<Vector3d> body_est, body_truth;
  size_t body_from = 0;
  bool body_truth_ok = rec.two_feet;
  int present = 0;
  for (int f = 0; f < kFootCount; ++f) {
    auto& tr = out.feet[f];
    if (!tr.present) continue;
    ++present;
    const auto& fd = rec.feet[f];
    json fj;
    if (tr.align_index < 0) {
      error = rec.path + ": the " + std::string(foot_name[f]) +
              " foot never stood still for the 1 s the alignment needs";
      return false;
    }
    const size_t a = size_t(tr.align_index);
    fj["align_index"] = a;
    fj["counters"] = {{"samples", tr.counters.samples}, {"zero_dt", tr.counters.zero_dt},
                      {"negative_dt", tr.counters.negative_dt}, {"zupt_samples", tr.counters.zupts},
                      {"gyro_clip_runs_repaired", tr.gyro_clip.runs_repaired},
                      {"gyro_clip_runs_passed", tr.gyro_clip.runs_passed},
                      {"gyro_clip_samples_raised", tr.gyro_clip.samples_raised},
                      {"accel_clip_runs_repaired", tr.accel_clip.runs_repaired},
                      {"accel_clip_runs_passed", tr.accel_clip.runs_passed},
                      {"accel_clip_samples_raised", tr.accel_clip.samples_raised}};
    tr.pos_world_m = tr.pos_nav_m;
    double distance = NAN;
    if (fd.has_truth_pos) {
      double rot = 0.0;
      Vector3d origin = fd.gt_pos_m[a];
      if (fd.has_truth_att) {
        tr.alignment = "initial pose from truth (position and heading at alignment)";
        rot = heading_of_body_x(fd.gt_q_world_from_body[a]);
      } else {
        // Position-only truth (PyShoe's Vicon set): its frame pairs with a
        // North-East navigation frame, as the source's own EKF uses (NED), so
        // the horizontal axes of our ENU estimate are swapped (a reflection)
        // before PyShoe's alignment. Measured on 2017-11-22-11-22-03: ARMSE
        // 0.95 m without the swap (a mirror image of the truth), 0.08 m with.
        tr.alignment = "ENU estimate as North-East, start shifted, rotated about z to the truth "
                       "at the first point >= 0.8 m away (PyShoe's rule)";
        for (auto& p : tr.pos_nav_m) std::swap(p.x(), p.y());
        rot = pyshoe_rotation(tr.pos_nav_m, fd.gt_pos_m, a);
      }
      const Eigen::Matrix3d Rz = Eigen::AngleAxisd(rot, Vector3d::UnitZ()).toRotationMatrix();
      for (size_t k = 0; k < tr.pos_nav_m.size(); ++k) tr.pos_world_m[k] = origin + Rz * tr.pos_nav_m[k];
      if (f == kLeftFoot && out.merge_index >= 0 && fd.has_truth_att && rec.feet[1].has_truth_att) {
        // Shared frame (corrected modes): from the merge on, the left foot's
        // navigation frame is the right foot's, anchored at the right foot's
        // truth pose at its alignment: the donning-pose assumption is scored.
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
        rot = heading_of_body_x(rec.feet[1].gt_q_world_from_body[ar]);
        tr.alignment = "shared frame: the right foot's truth pose at its alignment";
      }
      distance = truth_distance(fd, a);
      const ErrorStats s = error_stats(tr.pos_world_m, fd.gt_pos_m, a);
      fj.update(stats_json(s, distance));
      if (fd.has_truth_att) {
        const double yaw_true_end = heading_of_body_x(fd.gt_q_world_from_body.back());
        fj["heading_end_error_deg"] = wrap_pi(tr.yaw_nav_rad.back() + rot - yaw_true_end) * 180.0 / M_PI;
      }
      // PyShoe's own metric (ARMSE: horizontal error / sqrt(2), their alignment).
      {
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
        fj["source_armse_m"] = num_or_null(cnt ? acc / double(cnt) : NAN);
      }
    } else {
      tr.alignment = "none (no truth): navigation frame";
      distance = estimated_distance(tr);
      fj.update(stats_json(ErrorStats(), distance));
      body_truth_ok = false;
    }
    fj["alignment"] = tr.alignment;
    fj["distance_m"] = num_or_null(distance);
    const Vector3d lc = tr.pos_nav_m.back() - tr.pos_nav_m[a];
    fj["loop_closure_error_m"] = loop ? num_or_null(lc.head<2>().norm()) : json(nullptr);
    fj["loop_closure_error_pct"] = loop && distance > 0 ? num_or_null(100.0 * lc.head<2>().norm() / distance) : json(nullptr);
    fj["loop_closure_3d_error_m"] = loop ? num_or_null(lc.norm()) : json(nullptr);
    if (fd.has_truth_stance) {
      size_t tp = 0, fp = 0, fn = 0;
      for (size_t k = a; k < tr.stance.size(); ++k) {
        const bool e = tr.stance[k], t = fd.gt_stance[k];
        tp += e && t; fp += e && !t; fn += !e && t;
      }
      fj["stance_precision"] = num_or_null(tp + fp ? double(tp) / double(tp + fp) : NAN);
      fj["stance_recall"] = num_or_null(tp + fn ? double(tp) / double(tp + fn) : NAN);
    } else {
      fj["stance_precision"] = nullptr;
      fj["stance_recall"] = nullptr;
    }
    dists.push_back(distance);
    body_from = std::max(body_from, a);
    feet[foot_name[f]] = fj;
  }
  m["feet"] = feet;

  // Top-level keys: the body (mean of both feet) where both are present, else the one foot.
  static const char* kKeys[] = {"distance_m", "horizontal_end_error_m", "horizontal_rmse_m",
                                "horizontal_mean_error_m", "horizontal_max_error_m",
                                "horizontal_end_error_pct", "vertical_end_error_m",
                                "vertical_mean_abs_error_m", "vertical_max_abs_error_m",
                                "vertical_rmse_m", "loop_closure_error_m", "loop_closure_error_pct",
                                "loop_closure_3d_error_m", "stance_precision", "stance_recall",
                                "heading_end_error_deg", "source_armse_m", "along_track_end_error_m",
                                "cross_track_end_error_m"};
  if (present == 1) {
    const json& only = feet.begin().value();
    for (const char* k : kKeys) m[k] = only.contains(k) ? only[k] : json(nullptr);
    m["scored"] = feet.begin().key() + " foot";
  } else {
    m["scored"] = "body (mean of both feet)";
    const auto& L = out.feet[0];
    const auto& R = out.feet[1];
    const size_t n = L.pos_world_m.size();
    body_est.resize(n);
    for (size_t k = 0; k < n; ++k) body_est[k] = 0.5 * (L.pos_world_m[k] + R.pos_world_m[k]);
    const double distance = 0.5 * (dists[0] + dists[1]);
    m["distance_m"] = num_or_null(distance);
    if (body_truth_ok) {
      body_truth.resize(n);
      for (size_t k = 0; k < n; ++k) body_truth[k] = 0.5 * (rec.feet[0].gt_pos_m[k] + rec.feet[1].gt_pos_m[k]);
      m.update(stats_json(error_stats(body_est, body_truth, body_from), distance));
    } else {
      m.update(stats_json(ErrorStats(), distance));
    }
    if (body_truth_ok) {
      // Relative pose of the feet (left minus right): what the magnet
      // correction measures; scored at the end and as a mean over the walk.
      double acc = 0.0;
      size_t cnt = 0;
      for (size_t k = body_from; k < n; ++k) {
        const Vector3d e = (L.pos_world_m[k] - R.pos_world_m[k]) - (rec.feet[0].gt_pos_m[k] - rec.feet[1].gt_pos_m[k]);
        acc += e.norm();
        ++cnt;
      }
      const Vector3d e_end = (L.pos_world_m.back() - R.pos_world_m.back()) -
                             (rec.feet[0].gt_pos_m.back() - rec.feet[1].gt_pos_m.back());
      m["relative_end_error_m"] = e_end.norm();
      m["relative_mean_error_m"] = cnt ? acc / double(cnt) : NAN;
    }
    const Vector3d lc = body_est.back() - body_est[body_from];
    m["loop_closure_error_m"] = loop ? num_or_null(lc.head<2>().norm()) : json(nullptr);
    m["loop_closure_error_pct"] = loop && distance > 0 ? num_or_null(100.0 * lc.head<2>().norm() / distance) : json(nullptr);
    m["loop_closure_3d_error_m"] = loop ? num_or_null(lc.norm()) : json(nullptr);
    for (const char* k : {"stance_precision", "stance_recall", "heading_end_error_deg", "source_armse_m"}) {
      const json& a = feet["left"], &b = feet["right"];
      if (a.contains(k) && b.contains(k) && a[k].is_number() && b[k].is_number())
        m[k] = 0.5 * (a[k].get<double>() + b[k].get<double>());
      else
        m[k] = nullptr;
    }
  }
  if (rec.has_sidecar && rec.sidecar.contains("source_results")) {
    const auto& sr = rec.sidecar["source_results"];
    if (sr.contains("best_error") && sr["best_error"].is_number()) m["source_best_armse_m"] = sr["best_error"];
  }
  if (!m.contains("source_best_armse_m")) m["source_best_armse_m"] = nullptr;
  out.metrics = m;
  return true;
}

bool write_track_csv(const rec::Recording& rec, const EvalResult& res, const std::string& path,
                     std::string& error) {
  std::vector<std::string> names = {"t_s"};
  std::vector<int> dec = {6};
  const char* pre[2] = {"l_", "r_"};
  for (int f = 0; f < kFootCount; ++f) {
    if (!res.feet[f].present) continue;
    for (const char* c : {"x_m", "y_m", "z_m"}) { names.push_back(std::string(pre[f]) + c); dec.push_back(4); }
    names.push_back(std::string(pre[f]) + "stance");
    dec.push_back(0);
  }
  rec::CsvWriter w;
  if (!w.open(path, names, dec, error)) return false;
  std::vector<double> row(names.size());
  for (size_t k = 0; k < rec.rows; ++k) {
    size_t c = 0;
    row[c++] = double(rec.time_us[k]) * 1e-6;
    for (int f = 0; f < kFootCount; ++f) {
      if (!res.feet[f].present) continue;
      for (int i = 0; i < 3; ++i) row[c++] = res.feet[f].pos_world_m[k](i);
      row[c++] = res.feet[f].stance[k];
    }
    w.row(row.data());
  }
  return w.close(error);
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

bool write_plot_svg(const rec::Recording& rec, const EvalResult& res, const std::string& path,
                    std::string& error) {
  // Two panels: top view (x, y) and height over time, truth dashed.
  struct Series { std::vector<Eigen::Vector2d> pts; std::string color; bool dashed; std::string label; };
  std::vector<Series> top, side;
  const char* colors[2] = {"#1f77b4", "#d62728"};
  const char* names[2] = {"left", "right"};
  const size_t n = rec.rows, stride = std::max<size_t>(1, n / 3000);
  for (int f = 0; f < kFootCount; ++f) {
    const auto& tr = res.feet[f];
    if (!tr.present) continue;
    Series e{{}, colors[f], false, std::string(names[f]) + " estimate"}, es = e;
    Series t{{}, colors[f], true, std::string(names[f]) + " truth"}, ts = t;
    for (size_t k = 0; k < n; k += stride) {
      const double time = double(rec.time_us[k] - rec.time_us[0]) * 1e-6;
      e.pts.emplace_back(tr.pos_world_m[k].x(), tr.pos_world_m[k].y());
      es.pts.emplace_back(time, tr.pos_world_m[k].z());
      if (rec.feet[f].has_truth_pos && rec.feet[f].gt_pos_m[k].allFinite()) {
        t.pts.emplace_back(rec.feet[f].gt_pos_m[k].x(), rec.feet[f].gt_pos_m[k].y());
        ts.pts.emplace_back(time, rec.feet[f].gt_pos_m[k].z());
      }
    }
    top.push_back(e); side.push_back(es);
    if (!t.pts.empty()) { top.push_back(t); side.push_back(ts); }
  }
  std::ofstream o(path + ".partial");
  if (!o) {
    error = path + ": cannot create";
    return false;
  }
  const double W = 900, H1 = 600, H2 = 260, pad = 50;
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H1 + H2 + 3 * pad
    << "' font-family='sans-serif' font-size='12'>\n<rect width='100%' height='100%' fill='white'/>\n";
  auto panel = [&](const std::vector<Series>& ss, double y0, double h, bool equal, const std::string& title,
                   const std::string& xl, const std::string& yl) {
    double x_lo = 1e300, x_hi = -1e300, y_lo = 1e300, y_hi = -1e300;
    for (const auto& s : ss)
      for (const auto& p : s.pts) {
        x_lo = std::min(x_lo, p.x()); x_hi = std::max(x_hi, p.x());
        y_lo = std::min(y_lo, p.y()); y_hi = std::max(y_hi, p.y());
      }
    if (x_hi <= x_lo) x_hi = x_lo + 1;
    if (y_hi - y_lo < 0.5) { const double c = 0.5 * (y_hi + y_lo); y_lo = c - 0.25; y_hi = c + 0.25; }
    const double pw = W - 2 * pad;
    double sx = pw / (x_hi - x_lo), sy = h / (y_hi - y_lo);
    if (equal) sx = sy = std::min(sx, sy);
    o << "<text x='" << pad << "' y='" << y0 - 8 << "' font-weight='bold'>" << title << "</text>\n";
    o << "<rect x='" << pad << "' y='" << y0 << "' width='" << pw << "' height='" << h
      << "' fill='none' stroke='#999'/>\n";
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s: %.2f .. %.2f m   %s: %.2f .. %.2f m", xl.c_str(), x_lo, x_hi, yl.c_str(), y_lo, y_hi);
    o << "<text x='" << pad << "' y='" << y0 + h + 16 << "'>" << buf << "</text>\n";
    int li = 0;
    for (const auto& s : ss) {
      o << "<polyline fill='none' stroke='" << s.color << "' stroke-width='1.2'"
        << (s.dashed ? " stroke-dasharray='5,3' stroke-opacity='0.6'" : "") << " points='";
      for (const auto& p : s.pts) {
        std::snprintf(buf, sizeof buf, "%.1f,%.1f ", pad + (p.x() - x_lo) * sx, y0 + h - (p.y() - y_lo) * sy);
        o << buf;
      }
      o << "'/>\n";
      o << "<text x='" << W - pad - 160 << "' y='" << y0 + 16 + 14 * li++ << "' fill='" << s.color << "'>"
        << s.label << "</text>\n";
    }
  };
  panel(top, pad, H1, true, "Top view (truth dashed)", "x", "y");
  panel(side, 2 * pad + H1 + 10, H2, false, "Height over time (truth dashed)", "t [s]", "z");
  o << "</svg>\n";
  o.close();
  if (!o || std::rename((path + ".partial").c_str(), path.c_str()) != 0) {
    error = path + ": write failed";
    return false;
  }
  return true;
}

}  // namespace magstride::eval
