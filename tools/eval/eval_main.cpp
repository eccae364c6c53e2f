// magstride-eval: runs the navigation on one recording and scores it.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "tools/eval/evaluation.h"

using namespace magstride;

namespace {
const char* kAbout = R"(magstride-eval RECORDING.csv [options]

Runs the two-foot (or one-foot) navigation on a recording in the format of
shared/data/README.md (or the simulator's two-foot extension) and reports the
error against its truth columns. Exit 2 on bad usage or input.)";

const char* kBadSamples = R"(
Bad samples: the navigation's sample screen (common/pipeline/sample_screen.h)
drops a sample with a value not finite or beyond full scale (the
accel_full_scale, gyro_full_scale, mag_full_scale settings), a repeated time,
a time before the last or more than max_step_s after it; a time that
continues from a dropped one restarts the foot across the gap. Each kind is
warned on stderr with the first lines (FILE:LINE), counted in the table and
in the JSON's bad_samples; the run goes on (exit 0) unless --strict.
)";

const char* kMotions = R"(
Per motion (--json `motions`; simulated walks, from their gt_motion column):
per motion name over its contiguous segments from the scored track's first
aligned row: segments, rows, duration_s, distance_m (the truth's horizontal
path), horizontal_error_growth_m (the sum over segments of the horizontal
length of error(end) - error(start), error = estimate - truth, a segment's
end the first row of what follows) and _pct (per metre of the motion's
distance, null under 1 m), vertical_error_growth_m and _pct (|z| of the
same), rise_m (the truth's net climb) and vertical_error_growth_per_rise_pct,
vertical_error_change_m (signed), horizontal_rmse_m and
vertical_rmse_m over its rows; `feet` the same per foot; motion_segments
each segment in order. Null with motions_note without the column.
docs/evaluation.md has the definitions.
)";

// What the command line asks for, before the recording is read.
struct Args {
  eval::EvalOptions opt;
  std::vector<std::string> recordings;
  std::string track, zv_trace, plot, fits, zv_labels, sensor_params, detector = "shoe", precision = "float",
      mode = "classical";
  std::vector<std::string> sets;
  bool json = false, strict = false, list_settings = false;
};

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

// A number that is finite and nothing else (strtod takes "nan" and "inf").
bool finite_number(const std::string& s, double& v) {
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  return end != s.c_str() && *end == '\0' && std::isfinite(v);
}

// Validators without a description: the option's help says what it takes.
const CLI::Validator kFinite(
    [](std::string& s) {
      double v;
      return finite_number(s, v) ? std::string() : "not a finite number: '" + s + "'";
    },
    "");
const CLI::Validator kPositive(
    [](std::string& s) {
      double v;
      return finite_number(s, v) && v > 0 ? std::string() : "must be > 0, got '" + s + "'";
    },
    "");

// An option's help in lines of at most 64 characters (CLI11 indents them).
std::string wrap(const std::string& text) { return eval::wrapped(text, 64, 0); }

void add_options(CLI::App& app, Args& a) {
  app.add_option("recording", a.recordings, wrap("the recording (CSV with its JSON sidecar)"))
      ->type_name("RECORDING.csv");
  app.add_flag("--json", a.json, wrap("print one JSON object instead of the table"));
  app.add_flag("--strict", a.strict,
               wrap("exit 2 if the sample screen dropped or restarted across any sample (see below), after "
                    "reporting them"));
  app.add_option("--track", a.track, wrap("write the estimated track (t_s, per foot x,y,z,stance)"))
      ->type_name("FILE.csv");
  app.add_option("--zv-trace", a.zv_trace,
                 wrap("write the detector's trace (t_s, per foot log10 of the statistic and of the threshold it "
                      "was compared with, still, stance): what the stance decisions saw"))
      ->type_name("FILE.csv");
  app.add_option("--fits", a.fits,
                 wrap("write every T_c/C_c fit (time, segment start, status, applied, pivot, T_c, rotation; "
                      "world frame when known; kind 0 step 3 / 1 step 4, rms residual, samples used)"))
      ->type_name("FILE.csv");
  app.add_option("--plot", a.plot, wrap("draw the plan and height against the truth (matplotlib)"))->type_name("FILE.svg|.png|.pdf");
  app.add_option("--detector", a.detector, wrap("shoe (default), ared or amvd"))
      ->check(CLI::IsMember({"shoe", "ared", "amvd"}))
      ->type_name("NAME");
  app.add_option("--threshold", a.opt.threshold, wrap("detector threshold (default depends on the detector)"))
      ->check(kPositive)
      ->type_name("X");
  app.add_option("--window", a.opt.window, wrap("detector window in samples (default ~12.5 ms)"))
      ->check(CLI::Range(1, 32))
      ->type_name("N");
  app.add_option("--precision", a.precision, wrap("float (default, as on the MCU) or double (the oracle)"))
      ->check(CLI::IsMember({"float", "double"}))
      ->type_name("P");
  app.add_option("--mode", a.mode,
                 wrap("classical (default), patent, fused or chain: the magnet correction (two-foot recordings "
                      "with magnetometer); chain: patent's resets in both steps 3 and 4, each fit's heading shared "
                      "by both feet"))
      ->check(CLI::IsMember({"classical", "patent", "fused", "chain"}))
      ->type_name("M");
  app.add_option("--latitude-deg", a.opt.latitude_deg, "for gravity and Earth rate (default 52.23)")
      ->check(kFinite)
      ->type_name("DEG");
  app.add_option("--zv-labels", a.zv_labels,
                 wrap("take the still decision from column COL of CSV F (one row per recording row, e.g. "
                      "PyShoe's *_zv.csv) instead of the detector: separates detector errors from filter errors"))
      ->type_name("F:COL");
  app.add_option("--sensor-params", a.sensor_params,
                 wrap("per-sensor parameter sets (*.nav, matched to the sidecar's sensor.model; default "
                      "tools/params/nav; none: no set); --set overrides them"))
      ->type_name("DIR|none");
  app.add_option("--set", a.sets, wrap("a setting (repeatable; the list below, --list-settings for all)"))
      ->allow_extra_args(false)
      ->type_name("NAME=VALUE");
  app.add_flag("--list-settings", a.list_settings,
               wrap("print every setting: name, unit, default, range, where it applies, help"));
}

// The options into EvalOptions; dies on a --set the table refuses.
void apply_args(Args& a) {
  const std::map<std::string, DetectorKind> detectors = {
      {"shoe", DetectorKind::kShoe}, {"ared", DetectorKind::kAred}, {"amvd", DetectorKind::kAmvd}};
  const std::map<std::string, CorrectionMode> modes = {{"classical", CorrectionMode::kClassical},
                                                       {"patent", CorrectionMode::kPatent},
                                                       {"fused", CorrectionMode::kFused},
                                                       {"chain", CorrectionMode::kChain}};
  a.opt.detector = detectors.at(a.detector);
  a.opt.mode = modes.at(a.mode);
  a.opt.use_double = a.precision == "double";
  if (!a.sensor_params.empty()) a.opt.sensor_params_dir = a.sensor_params == "none" ? "" : a.sensor_params;
  for (const std::string& kv : a.sets) {
    const auto eq = kv.find('=');
    if (eq == std::string::npos) die("--set takes NAME=VALUE, got '" + kv + "'");
    const std::string name = kv.substr(0, eq), text = kv.substr(eq + 1);
    double value = 0;
    std::string error;
    if (!finite_number(text, value)) die("--set " + kv + ": '" + text + "' is not a finite number");
    if (!eval::check_param(name, value, error)) die("--set " + kv + ": " + error);
    a.opt.params.emplace_back(name, value);
  }
}

// Parses argv into a; exits 0 after --help, 2 on a usage error.
void parse_args(int argc, char** argv, Args& a) {
  CLI::App app{kAbout, "magstride-eval"};
  app.footer("\nSettings (--set NAME=VALUE, or NAME = VALUE in a sensor's .nav; SI units;\n"
             "--list-settings for defaults and ranges):\n" +
             eval::settings_help_text() + kBadSamples + kMotions);
  app.get_formatter()->column_width(30);
  add_options(app, a);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    std::exit(app.exit(e));
  } catch (const CLI::ParseError& e) {
    die(std::string(e.what()) + " (see --help)");
  }
  if (a.list_settings) {
    std::fputs(eval::settings_table_text().c_str(), stdout);
    std::exit(0);
  }
  if (a.recordings.empty()) die("no recording given (see --help)");
  if (a.recordings.size() > 1) die("one recording at a time (tools/accuracy takes many)");
  apply_args(a);
}

// Whether `key` holds figures of kind `is_scored`; prints `label`'s "not
// scored" line with its note when it is there without them.
template <typename IsScored>
bool scored(const nlohmann::json& m, const char* key, const char* note_key, const char* label, IsScored is_scored) {
  if (!m.contains(key)) return false;
  if (is_scored(m[key])) return true;
  const auto& note = m[note_key];
  std::printf("%-14s not scored: %s\n", label, note.is_string() ? note.get<std::string>().c_str() : "-");
  return false;
}

// The applied step-3 fits against the truth (fit_truth.h), where scored.
void print_fit_truth(const nlohmann::json& m) {
  if (!scored(m, "relative_fit_error_m", "relative_fit_error_note", "fits vs truth",
              [](const nlohmann::json& v) { return v.is_number(); }))
    return;
  std::printf("fits vs truth  %.1f mm, %.2f deg RMS up to 0.5 m (%zu fits)", 1000 * m["relative_fit_error_m"].get<double>(),
              m["relative_fit_error_deg"].get<double>(), m["relative_fit_error_fits"].get<size_t>());
  for (const auto& b : m["relative_fit_error_bands"])
    if (b["rms_m"].is_number())
      std::printf("; %.2f-%.2f m %.1f mm", b["band_m"][0].get<double>(), b["band_m"][1].get<double>(),
                  1000 * b["rms_m"].get<double>());
  std::printf("\n");
}

// The per-motion figures (motion_figures.h), where the walk has them.
void print_motions(const nlohmann::json& m) {
  if (!scored(m, "motions", "motions_note", "motions", [](const nlohmann::json& v) { return v.is_object(); })) return;
  std::printf("\n%-14s %5s %8s %8s %10s %9s %10s %9s %9s %9s\n", "motion", "segs", "dur s", "dist m", "h_grow m",
              "h_grow %", "v_grow m", "v_chg m", "h_rmse m", "v_rmse m");
  std::vector<std::pair<int, std::string>> by_code;  // the simulator's order, not the names'
  for (auto it = m["motions"].begin(); it != m["motions"].end(); ++it) by_code.emplace_back(it.value()["code"], it.key());
  std::sort(by_code.begin(), by_code.end());
  for (const auto& [code, name] : by_code) {
    const auto& j = m["motions"][name];
    std::printf("%-14s %5zu %8s %8s %10s %9s %10s %9s %9s %9s\n", name.c_str(), j["segments"].get<size_t>(),
                fmt(j, "duration_s", "%.1f").c_str(), fmt(j, "distance_m", "%.2f").c_str(),
                fmt(j, "horizontal_error_growth_m").c_str(), fmt(j, "horizontal_error_growth_pct").c_str(),
                fmt(j, "vertical_error_growth_m").c_str(), fmt(j, "vertical_error_change_m").c_str(),
                fmt(j, "horizontal_rmse_m").c_str(), fmt(j, "vertical_rmse_m").c_str());
  }
  if (m["motions_unlabelled_rows"].get<size_t>() > 0)
    std::printf("(%zu scored rows without a motion code)\n", m["motions_unlabelled_rows"].get<size_t>());
}

// The table on stdout (without --json).
void print_table(const rec::Recording& r, const eval::EvalResult& res, const Args& a) {
  const auto& m = res.metrics;
  std::printf("recording      %s\n", a.recordings[0].c_str());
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
  const auto& b = m["bad_samples"];
  std::printf("\nbad samples    %zu", b["total"].get<size_t>());
  for (auto it = b.begin(); it != b.end(); ++it)
    if (it.key() != "total" && it.key() != "feet" && it.value().get<size_t>() > 0)
      std::printf(", %s %zu", it.key().c_str(), it.value().get<size_t>());
  std::printf("\n");
  print_fit_truth(m);
  print_motions(m);
  if (!a.plot.empty()) std::printf("\nplot           %s\n", a.plot.c_str());
  if (!a.track.empty()) std::printf("track          %s\n", a.track.c_str());
  if (!a.zv_trace.empty()) std::printf("zv trace       %s\n", a.zv_trace.c_str());
}
}  // namespace

int main(int argc, char** argv) {
  Args a;
  a.opt.sensor_params_dir = std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/params/nav";
  parse_args(argc, argv, a);
  const std::string& path = a.recordings[0];
  rec::Recording r;
  std::string error;
  if (!rec::load_recording(path, r, error)) die(error);
  if (!a.zv_labels.empty()) {
    const auto colon = a.zv_labels.rfind(':');
    if (colon == std::string::npos) die("--zv-labels takes FILE:COLUMN");
    if (!eval::read_zv_labels(a.zv_labels.substr(0, colon), a.zv_labels.substr(colon + 1), a.opt.zv_labels, error))
      die(error);
  }
  eval::EvalResult res;
  if (!eval::evaluate(r, a.opt, res, error)) die(error);
  const size_t bad = report_bad_samples(r, res);
  if (a.strict && bad > 0) die(path + ": " + std::to_string(bad) + " bad samples (--strict)");
  if (!a.track.empty() && !eval::write_track_csv(r, res, a.track, error)) die(error);
  if (!a.zv_trace.empty() && !eval::write_zv_trace_csv(r, res, a.zv_trace, error)) die(error);
  if (!a.fits.empty() && !eval::write_fits_csv(r, res, a.fits, error)) die(error);
  if (!a.plot.empty()) {
    if (!eval::write_plot(r, res, a.plot, error)) die(error);
    res.metrics["plot"] = a.plot;
  }
  if (a.json) {
    std::printf("%s\n", res.metrics.dump().c_str());
    return 0;
  }
  print_table(r, res, a);
  return 0;
}
