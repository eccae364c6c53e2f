// magstride-eval: runs the navigation on one recording and scores it.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

#include "tools/eval/evaluation.h"

using namespace magstride;

namespace {
const char* kUsage = R"(usage: magstride-eval RECORDING.csv [options]

Runs the two-foot (or one-foot) navigation on a recording in the format of
shared/data/README.md (or the simulator's two-foot extension) and reports the
error against its truth columns.

  --json              print one JSON object instead of the table
  --strict            exit 2 if the sample screen dropped or restarted across
                      any sample (see below), after reporting them
  --track FILE.csv    write the estimated track (t_s, per foot x,y,z,stance)
  --fits FILE.csv     write every T_c/C_c fit (time, segment start, status,
                      applied, pivot, T_c, rotation; world frame when known;
                      kind 0 step 3 / 1 step 4, rms residual, samples used)
  --plot FILE.svg     draw top and side views against the truth
  --detector NAME     shoe (default), ared or amvd
  --threshold X       detector threshold (default depends on the detector)
  --window N          detector window in samples (default ~12.5 ms)
  --precision P       float (default, as on the MCU) or double (the oracle)
  --mode M            classical (default), patent, fused or chain: the magnet
                      correction (two-foot recordings with magnetometer);
                      chain: patent's resets in both steps 3 and 4, each
                      fit's heading shared by both feet
  --latitude-deg DEG  for gravity and Earth rate (default 52.23)
  --zv-labels F:COL   take the still decision from column COL of CSV F (one row
                      per recording row, e.g. PyShoe's *_zv.csv) instead of the
                      detector: separates detector errors from filter errors
  --sensor-params DIR|none
                      per-sensor parameter sets (*.nav, matched to the
                      sidecar's sensor.model; default tools/params/nav);
                      --set overrides them
  --set NAME=VALUE    override a filter or detector parameter (repeatable):
                      accel_noise gyro_noise accel_bias_rw gyro_bias_rw
                      zupt_sigma zaru_sigma init_tilt_sigma
                      init_accel_bias_sigma init_gyro_bias_sigma
                      sigma_accel sigma_gyro min_stance_s zaru (0/1)
                      align_gyro_sd_max (rad/s: the start window's rate
                      spread up to which its mean is the gyro bias)
                      adaptive (0/1: gait-adaptive detector threshold)
                      adapt_margin adapt_max adapt_block_s adapt_blocks
                      window_s (detector window in seconds, as --window)
                      fast_window_s (the adaptive detector's fast-gait window,
                      s; 0: none)
                      centered (0/1: trailing detector window)
                      fit_delay_samples (the firmware's deferred fit: the
                      correction lands this many samples after the stance end)
                      search_delay_factor (a searched segment's correction
                      lands this many times later; default 3)
                      fit_variant (0: A field matching, 1: B geomagnetic residual),
                      step4 (1: also fit while the magnet foot stands, METHOD.md
                      step 4), both_feet (fused: 1 both feet share a correction,
                      0 the corrected foot alone), patent_step4_yaw (1: patent's
                      step 4 also turns the foot), share_heading (1: patent's
                      fits turn both feet, each by its share of the heading
                      error, not the corrected foot alone), track_yaw (0: the
                      fit's rigid track model), still_ambient_turns (0: step 3's
                      ambient one constant, not turning with the sensor),
                      donning_from_truth (1: the
                      feet's relative start pose from the truth, as classical
                      is scored, not the donning guess),
                      forefoot_lever_x/y/z (the rocker ZUPT's lever from the
                      IMU to the forefoot, body axes; default: the sidecar's
                      boot.forefoot_in_imu_body_m, then the sensor's .nav),
                      rocker (0: the plain ZUPT whatever the lever),
                      rocker_flat_rate (rad/s: the stance's foot-flat rate
                      from which the lever applies), gyro_clip (rad/s: a
                      |rate| from which a gyro reading counts as clipped and
                      its run is repaired; 0: off, the default; the GX5-25's
                      .nav sets 9.05), accel_clip_x/y/z (m/s^2: the same for
                      each accelerometer axis; the GX5-25's .nav sets y and
                      z to 62.5), gyro_clip_max_run_s (the longest run
                      repaired, gyro or accelerometer, default 0.08 s),
                      accel_full_scale (m/s^2, default 420), gyro_full_scale
                      (rad/s, default 70), mag_full_scale (uT, default 5000):
                      a sample beyond is dropped; max_step_s (default 0.05:
                      the longest time step integrated across); SI units
  -h, --help          this text

Bad samples: the navigation's sample screen (common/pipeline/sample_screen.h)
drops a sample with a value not finite or beyond full scale (the
accel_full_scale, gyro_full_scale, mag_full_scale settings), a repeated time,
a time before the last or more than max_step_s after it; a time that
continues from a dropped one restarts the foot across the gap. Each kind is
warned on stderr with the first lines (FILE:LINE), counted in the table and
in the JSON's bad_samples; the run goes on (exit 0) unless --strict.
)";

[[noreturn]] void die(const std::string& m) {
  std::fprintf(stderr, "magstride-eval: %s\n", m.c_str());
  std::exit(2);
}

// Warns on stderr about what the sample screen and the numeric guard did,
// FILE:LINE for the first rows of each kind; returns the total.
size_t report_bad_samples(const rec::Recording& r, const eval::EvalResult& res) {
  static const std::map<std::string, const char*> kWhat = {
      {"non_finite", "a value not finite: sample dropped"},
      {"beyond_full_scale", "a value beyond the full scale: sample dropped"},
      {"repeated_time", "the time repeats the last sample's: sample dropped"},
      {"time_backwards", "the time goes back: sample dropped"},
      {"time_jump", "the time jumps forward beyond max_step_s: sample dropped"},
      {"time_rebase", "the time continues from a dropped sample's: the foot restarts across the gap"},
      {"mag_rejected", "a magnetometer value not finite or beyond its full scale: reading dropped"},
      {"numeric_reset", "the filter lost its numbers (not finite or not positive definite): the foot restarts"}};
  const char* foot_name[2] = {"left", "right"};
  size_t total = 0;
  for (int f = 0; f < 2; ++f) {
    for (const auto& [kind, count] : res.issues[f].count) {
      total += count;
      const auto& rows = res.issues[f].first_rows.at(kind);
      for (size_t i = 0; i < rows.size(); ++i) {
        const size_t line = rows[i] < r.lines.size() ? r.lines[rows[i]] : rows[i] + 2;
        std::fprintf(stderr, "magstride-eval: %s:%zu: %s foot: %s\n", r.path.c_str(), line, foot_name[f],
                     kWhat.count(kind) ? kWhat.at(kind) : kind.c_str());
      }
      if (count > rows.size())
        std::fprintf(stderr, "magstride-eval: %s: %s foot: %zu more of '%s' (bad_samples in --json)\n", r.path.c_str(),
                     foot_name[f], count - rows.size(), kind.c_str());
    }
  }
  if (total > 0)
    std::fprintf(stderr, "magstride-eval: %s: %zu bad samples in all (bad_samples in --json; --strict refuses them)\n",
                 r.path.c_str(), total);
  return total;
}

std::string fmt(const nlohmann::json& j, const char* key, const char* f = "%.3f") {
  if (!j.contains(key) || !j[key].is_number()) return "-";
  char b[64];
  std::snprintf(b, sizeof b, f, j[key].get<double>());
  return b;
}
}  // namespace

int main(int argc, char** argv) {
  eval::EvalOptions opt;
  opt.sensor_params_dir = std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/params/nav";
  std::string path, track, plot, fits_path;
  bool json_out = false, strict = false;
  std::string zv_arg;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) die(a + " needs a value (see --help)");
      return argv[++i];
    };
    auto number = [&](const std::string& s) {
      char* e = nullptr;
      const double v = std::strtod(s.c_str(), &e);
      if (e == s.c_str() || *e || !std::isfinite(v)) die("bad number for " + a + ": '" + s + "'");
      return v;
    };
    if (a == "-h" || a == "--help") { std::fputs(kUsage, stdout); return 0; }
    else if (a == "--json") json_out = true;
    else if (a == "--strict") strict = true;
    else if (a == "--track") track = next();
    else if (a == "--fits") fits_path = next();
    else if (a == "--plot") plot = next();
    else if (a == "--detector") {
      const std::string d = next();
      if (d == "shoe") opt.detector = DetectorKind::kShoe;
      else if (d == "ared") opt.detector = DetectorKind::kAred;
      else if (d == "amvd") opt.detector = DetectorKind::kAmvd;
      else die("unknown detector '" + d + "' (shoe, ared, amvd)");
    } else if (a == "--threshold") { opt.threshold = number(next()); if (opt.threshold <= 0) die("--threshold must be > 0"); }
    else if (a == "--window") {
      const double w = number(next());
      if (w < 1 || w > 32 || w != std::floor(w)) die("--window must be an integer in [1, 32]");
      opt.window = int(w);
    } else if (a == "--mode") {
      const std::string md = next();
      if (md == "classical") opt.mode = CorrectionMode::kClassical;
      else if (md == "patent") opt.mode = CorrectionMode::kPatent;
      else if (md == "fused") opt.mode = CorrectionMode::kFused;
      else if (md == "chain") opt.mode = CorrectionMode::kChain;
      else die("--mode is classical, patent, fused or chain");
    } else if (a == "--precision") {
      const std::string p = next();
      if (p == "float") opt.use_double = false;
      else if (p == "double") opt.use_double = true;
      else die("--precision is float or double");
    } else if (a == "--latitude-deg") opt.latitude_deg = number(next());
    else if (a == "--zv-labels") zv_arg = next();
    else if (a == "--sensor-params") {
      const std::string d = next();
      opt.sensor_params_dir = d == "none" ? "" : d;
    }
    else if (a == "--set") {
      const std::string kv = next();
      const auto eq = kv.find('=');
      if (eq == std::string::npos) die("--set takes NAME=VALUE, got '" + kv + "'");
      const std::string name = kv.substr(0, eq);
      if (!eval::is_known_param(name)) die("--set: unknown parameter '" + name + "' (see --help)");
      const double value = number(kv.substr(eq + 1));
      std::string why;
      if (!eval::param_value_ok(name, value, why)) die("--set " + name + ": " + why + ", got '" + kv.substr(eq + 1) + "'");
      opt.params.emplace_back(name, value);
    }
    else if (!a.empty() && a[0] == '-') die("unknown option '" + a + "' (see --help)");
    else if (path.empty()) path = a;
    else die("one recording at a time (tools/accuracy takes many)");
  }
  if (path.empty()) die("no recording given (see --help)");

  rec::Recording r;
  std::string error;
  if (!rec::load_recording(path, r, error)) die(error);
  if (!zv_arg.empty()) {
    const auto colon = zv_arg.rfind(':');
    if (colon == std::string::npos) die("--zv-labels takes FILE:COLUMN");
    if (!eval::read_zv_labels(zv_arg.substr(0, colon), zv_arg.substr(colon + 1), opt.zv_labels, error)) die(error);
  }
  eval::EvalResult res;
  if (!eval::evaluate(r, opt, res, error)) die(error);
  const size_t bad = report_bad_samples(r, res);
  if (strict && bad > 0) die(path + ": " + std::to_string(bad) + " bad samples (--strict)");
  if (!track.empty() && !eval::write_track_csv(r, res, track, error)) die(error);
  if (!fits_path.empty() && !eval::write_fits_csv(r, res, fits_path, error)) die(error);
  if (!plot.empty()) {
    if (!eval::write_plot_svg(r, res, plot, error)) die(error);
    res.metrics["plot"] = plot;
  }
  if (json_out) {
    std::printf("%s\n", res.metrics.dump().c_str());
    return 0;
  }
  const auto& m = res.metrics;
  std::printf("recording      %s\n", path.c_str());
  std::printf("samples        %zu over %.1f s at %.1f Hz, %s, detector %s\n", r.rows,
              m["duration_s"].get<double>(), res.rate_hz, m["precision"].get<std::string>().c_str(),
              m["detector"].get<std::string>().c_str());
  std::printf("\n%-28s %12s", "metric", m["scored"].get<std::string>() == "body (mean of both feet)" ? "body" : "foot");
  for (auto it = m["feet"].begin(); it != m["feet"].end(); ++it) std::printf(" %12s", it.key().c_str());
  std::printf("\n");
  const char* rows[][2] = {{"distance_m", "%.2f"}, {"horizontal_end_error_m", "%.3f"},
                           {"horizontal_end_error_pct", "%.3f"}, {"horizontal_rmse_m", "%.3f"},
                           {"horizontal_mean_error_m", "%.3f"}, {"horizontal_max_error_m", "%.3f"},
                           {"vertical_end_error_m", "%.3f"}, {"vertical_mean_abs_error_m", "%.3f"},
                           {"vertical_max_abs_error_m", "%.3f"}, {"loop_closure_error_m", "%.3f"},
                           {"loop_closure_error_pct", "%.3f"}, {"heading_end_error_deg", "%.3f"},
                           {"stance_precision", "%.3f"}, {"stance_recall", "%.3f"},
                           {"source_armse_m", "%.3f"}, {"source_best_armse_m", "%.3f"}};
  for (const auto& row : rows) {
    std::printf("%-28s %12s", row[0], fmt(m, row[0], row[1]).c_str());
    for (auto it = m["feet"].begin(); it != m["feet"].end(); ++it) std::printf(" %12s", fmt(it.value(), row[0], row[1]).c_str());
    std::printf("\n");
  }
  {
    const auto& b = m["bad_samples"];
    std::printf("\nbad samples    %zu", b["total"].get<size_t>());
    for (auto it = b.begin(); it != b.end(); ++it)
      if (it.key() != "total" && it.key() != "feet" && it.value().get<size_t>() > 0)
        std::printf(", %s %zu", it.key().c_str(), it.value().get<size_t>());
    std::printf("\n");
  }
  if (!plot.empty()) std::printf("\nplot           %s\n", plot.c_str());
  if (!track.empty()) std::printf("track          %s\n", track.c_str());
  return 0;
}
