// Offline evaluation: runs the shared NavPipeline over a recording and scores
// the track against the recording's truth. The navigation itself is never
// re-implemented here.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "common/pipeline/nav_pipeline.h"
#include "host/recording/recording.h"

namespace magstride::eval {

struct EvalOptions {
  DetectorKind detector = DetectorKind::kShoe;
  bool use_double = false;  // run the double instantiation (the oracle)
  CorrectionMode mode = CorrectionMode::kClassical;  // the magnet correction
  double latitude_deg = 52.23;
  double threshold = -1.0;  // <0: the detector's default
  int window = 0;           // 0: default for the rate
  // Overrides by name: the settings table's (check_param; --list-settings).
  std::vector<std::pair<std::string, double>> params;
  // Reference still labels (one per recording row) replacing the detector's
  // decision, for the one-foot case; empty: the detector decides.
  std::vector<uint8_t> zv_labels;
  // Folder of per-sensor parameter sets (*.nav: `sensor_match = TEXT` plus
  // settings, `NAME = VALUE`); the first whose TEXT occurs in the sidecar's
  // sensor.model applies before `params`. Empty: none.
  std::string sensor_params_dir;
};

// Median of the positive sample intervals, s (0 if none): the evaluation's
// sample rate is its inverse.
double median_dt_s(const std::vector<int64_t>& t_us);

// The per-sensor parameter set for a sensor model: its path and overrides, or
// an empty path when none matches; false with `error` on a malformed file
// or an entry check_param refuses ("FILE: what (line N)").
bool find_sensor_params(const std::string& dir, const std::string& model, std::string& path,
                        std::vector<std::pair<std::string, double>>& params, std::string& error);

// Reads a column of 0/1 labels from a CSV (e.g. PyShoe's *_zv.csv).
bool read_zv_labels(const std::string& path, const std::string& column, std::vector<uint8_t>& out,
                    std::string& error);

// Whether --set and a .nav may set `name`: a setting of the table
// (common/pipeline/settings.h) that no other source sets (Setting::set_by).
bool is_known_param(const std::string& name);
// The one check for --set and a .nav: false with the whole message
// (unknown name, set elsewhere, or what the value must be and what it was).
bool check_param(const std::string& name, double value, std::string& error);
// `text` in lines of at most `width` characters, broken at spaces, each
// after the first indented by `indent` (the settings' help, the --help text).
std::string wrapped(const std::string& text, size_t width, size_t indent);

// The settings table as magstride-eval --list-settings prints it: name,
// unit, default, range, where, help; one row each.
std::string settings_table_text();
// The settings --set takes, by where they apply, for --help.
std::string settings_help_text();

// Default configuration for a sample rate (default_pipeline_config), the
// options' detector, window, threshold and mode, then `params` in order.
PipelineConfig<double> default_config(const EvalOptions& opt, double rate_hz);
// The boot's geometry, where the sidecar has it (`boot.forefoot_in_imu_body_m`,
// the rocker ZUPT's lever), as forefoot_lever_x/y/z parameters appended to
// `params`. False with `error` for a malformed entry; nothing for none.
bool boot_params_from_sidecar(const nlohmann::json& sidecar, std::vector<std::pair<std::string, double>>& params,
                              std::string& error);
// What a recording brings before any --set: its sidecar's boot geometry,
// then the parameter set of its sensor (a .nav in `nav_dir` matching the
// sidecar's sensor.model; `nav_path` names it, empty for none).
bool recording_params(const rec::Recording& rec, const std::string& nav_dir,
                      std::vector<std::pair<std::string, double>>& params, std::string& nav_path, std::string& error);
// The magnet geometry (lever arms, axis, moment) from a simulator sidecar;
// false with `error` when the sidecar lacks it.
bool relpose_geometry_from_sidecar(const nlohmann::json& sidecar, RelPoseConfig<double>& cfg,
                                   std::string& error);

struct FootTrack {
  bool present = false;
  // Per sample, navigation frame (ENU; for position-only truth, North-East-Up:
  // see the alignment in evaluation.cpp).
  std::vector<Eigen::Vector3d> pos_nav_m;
  std::vector<Eigen::Vector3d> pos_world_m;  // aligned to the truth's frame (if any)
  std::vector<double> yaw_nav_rad;
  // Per sample, the estimated attitude (navigation frame): the fits' rotation
  // error against the truth (fit_truth.h).
  std::vector<Eigen::Quaterniond> q_nav_from_body;
  std::vector<uint8_t> stance, still;
  // Per sample, the detector's statistic and the threshold it was compared
  // with for that sample's still flag (--zv-trace).
  std::vector<double> zv_statistic, zv_threshold;
  long align_index = -1;
  FootCounters counters;
  ClipCounters gyro_clip, accel_clip;
  std::string alignment;  // how pos_world was obtained
};

// One T_c/C_c fit as the corrector saw it (navigation frame; world frame
// after the evaluation's alignment, when the truth allows it).
struct FitRecord {
  long index = -1, segment_start = -1;  // samples: the fit, the right foot's stance start
  int status = 0;
  bool applied = false;
  Eigen::Vector3d T_c_m = Eigen::Vector3d::Zero(), rot_c_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d pivot_m = Eigen::Vector3d::Zero();
  bool world = false;  // the three vectors above are in the truth's frame
  int kind = 0;        // SegmentKind: 0 step 3 (magnet foot corrected), 1 step 4
  double rms_uT = 0;   // weighted rms residual at the sensor's noise
  int used = 0;        // samples the fit used
};

// What the pipeline's sample screen and numeric guard did to one foot's
// samples, per kind (verdict_name's, plus "mag_rejected" and
// "numeric_reset"): how many, and the recording rows of the first few.
struct SampleIssues {
  static constexpr size_t kFirstRows = 5;
  std::map<std::string, size_t> count;
  std::map<std::string, std::vector<size_t>> first_rows;
  size_t total() const {
    size_t n = 0;
    for (const auto& [kind, c] : count) n += c;
    return n;
  }
};

struct EvalResult {
  SampleIssues issues[2];
  long merge_index = -1;   // corrected modes: when the feet began sharing a frame
  // The truth's frame from the shared navigation frame (a turn about the
  // vertical; pos_world = origin + this * pos_nav), where anchored.
  Eigen::Matrix3d world_from_shared_nav = Eigen::Matrix3d::Identity();
  std::vector<FitRecord> fit_log;
  RelPoseCounters fits;
  nlohmann::json metrics;  // the --json object
  FootTrack feet[2];
  double rate_hz = 0.0;
};

// Runs the navigation and computes the metrics. Returns false with `error` on
// input it cannot evaluate.
bool evaluate(const rec::Recording& rec, const EvalOptions& opt, EvalResult& out, std::string& error);

bool write_track_csv(const rec::Recording& rec, const EvalResult& res, const std::string& path,
                     std::string& error);
// The detector's trace (--zv-trace): per row and foot, log10 of the
// statistic and of its threshold, the still flag and the stance.
bool write_zv_trace_csv(const rec::Recording& rec, const EvalResult& res, const std::string& path,
                        std::string& error);
// The fit log (--fits): one row per fit, world frame where available.
bool write_fits_csv(const rec::Recording& rec, const EvalResult& res, const std::string& path, std::string& error);
// The plan (equal aspect) and height against the truth, drawn by matplotlib
// (tools/plots/track.py) as SVG, PNG or PDF by the path's extension.
bool write_plot(const rec::Recording& rec, const EvalResult& res, const std::string& path, std::string& error);

}  // namespace magstride::eval
