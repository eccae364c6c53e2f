#include "tools/eval/motion_figures.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>

namespace magstride::eval {

namespace {

using Eigen::Vector3d;
using nlohmann::json;

constexpr const char* kColumn = "gt_motion";
constexpr const char* kFootNames[2] = {"left", "right"};

json num_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

// The names by code: the simulator's, then the sidecar's motion_codes over
// them (a sidecar names the codes of the walk it describes).
std::map<int, std::string> motion_names(const rec::Recording& rec) {
  std::map<int, std::string> names;
  for (size_t i = 0; i < sizeof(kMotionNames) / sizeof(kMotionNames[0]); ++i) names[int(i)] = kMotionNames[i];
  if (!rec.has_sidecar || !rec.sidecar.contains("motion_codes") || !rec.sidecar["motion_codes"].is_object())
    return names;
  for (const auto& [key, value] : rec.sidecar["motion_codes"].items()) {
    char* end = nullptr;
    const long code = std::strtol(key.c_str(), &end, 10);
    if (end != key.c_str() && *end == '\0' && code >= 0 && value.is_string()) names[int(code)] = value;
  }
  return names;
}

// What one motion's segments add up to on one track.
struct MotionSums {
  size_t segments = 0, rows = 0, growth_segments = 0;
  double duration_s = 0, distance_m = 0, rise_m = 0;
  double h_growth_m = 0, v_growth_m = 0, v_change_m = 0;  // over the segments whose ends are finite
  double sq_h_m2 = 0, sq_v_m2 = 0;                          // over the rows whose error is finite
};

// The track whose error is scored: estimate and truth per row, both in the
// truth's frame (EvalResult's pos_world_m).
struct ScoredTrack {
  std::vector<Vector3d> est, truth;
};

// Segment [s, e) of one motion: e is the first row of whatever follows
// (the recording's last row for the last segment), so a segment's end is the
// next one's start and the growths of a walk's segments chain.
// Returns the segment's own entry for `motion_segments`.
json add_segment(const rec::Recording& rec, const ScoredTrack& tr, size_t s, size_t e, MotionSums& sum) {
  const size_t end = std::min(e, tr.est.size() - 1);
  const double duration_s = double(rec.time_us[end] - rec.time_us[s]) * 1e-6;
  double distance_m = 0;
  for (size_t k = s + 1; k <= end; ++k) {
    const Vector3d step = tr.truth[k] - tr.truth[k - 1];
    if (step.allFinite()) distance_m += step.head<2>().norm();
  }
  // The net climb, end against start: what a floor count needs, not the bob.
  const double rise_m = std::fabs(tr.truth[end].z() - tr.truth[s].z());
  ++sum.segments;
  sum.duration_s += duration_s;
  sum.distance_m += distance_m;
  if (std::isfinite(rise_m)) sum.rise_m += rise_m;
  json seg = {{"start_s", double(rec.time_us[s] - rec.time_us.front()) * 1e-6},
              {"duration_s", duration_s},
              {"distance_m", distance_m},
              {"rise_m", num_or_null(rise_m)},
              {"horizontal_error_growth_m", nullptr},
              {"vertical_error_change_m", nullptr}};
  const Vector3d e_start = tr.est[s] - tr.truth[s], e_end = tr.est[end] - tr.truth[end];
  if (e_start.allFinite() && e_end.allFinite()) {
    ++sum.growth_segments;
    const Vector3d d = e_end - e_start;
    sum.h_growth_m += d.head<2>().norm();
    sum.v_growth_m += std::fabs(d.z());
    sum.v_change_m += d.z();
    seg["horizontal_error_growth_m"] = d.head<2>().norm();
    seg["vertical_error_change_m"] = d.z();
  }
  for (size_t k = s; k < e; ++k) {
    const Vector3d err = tr.est[k] - tr.truth[k];
    if (!err.allFinite()) continue;
    ++sum.rows;
    sum.sq_h_m2 += err.head<2>().squaredNorm();
    sum.sq_v_m2 += err.z() * err.z();
  }
  return seg;
}

// Every motion's sums over the rows from `from` on, by code; each segment's
// entry (with its code) appended to `segments`.
std::map<int, MotionSums> motion_sums(const rec::Recording& rec, const ScoredTrack& tr, const std::vector<int>& codes,
                                      size_t from, json& segments) {
  std::map<int, MotionSums> sums;
  const size_t n = tr.est.size();
  for (size_t s = from; s < n;) {
    size_t e = s + 1;
    while (e < n && codes[e] == codes[s]) ++e;
    if (codes[s] >= 0) {
      json seg = add_segment(rec, tr, s, e, sums[codes[s]]);
      seg["code"] = codes[s];
      segments.push_back(seg);
    }
    s = e;
  }
  return sums;
}

std::string name_of(const std::map<int, std::string>& names, int code) {
  const auto it = names.find(code);
  return it != names.end() ? it->second : "motion_" + std::to_string(code);
}

json sums_json(const MotionSums& s) {
  const bool grown = s.growth_segments > 0, per_metre = grown && s.distance_m >= kMotionMinDistanceForPct_m,
             per_rise = grown && s.rise_m >= kMotionMinRiseForPct_m;
  json j;
  j["segments"] = s.segments;
  j["rows"] = s.rows;
  j["duration_s"] = num_or_null(s.duration_s);
  j["distance_m"] = num_or_null(s.distance_m);
  j["rise_m"] = num_or_null(s.rise_m);
  j["horizontal_error_growth_m"] = grown ? num_or_null(s.h_growth_m) : json(nullptr);
  j["horizontal_error_growth_pct"] = per_metre ? num_or_null(100.0 * s.h_growth_m / s.distance_m) : json(nullptr);
  j["vertical_error_growth_m"] = grown ? num_or_null(s.v_growth_m) : json(nullptr);
  j["vertical_error_growth_pct"] = per_metre ? num_or_null(100.0 * s.v_growth_m / s.distance_m) : json(nullptr);
  j["vertical_error_growth_per_rise_pct"] = per_rise ? num_or_null(100.0 * s.v_growth_m / s.rise_m) : json(nullptr);
  j["vertical_error_change_m"] = grown ? num_or_null(s.v_change_m) : json(nullptr);
  j["horizontal_rmse_m"] = s.rows ? num_or_null(std::sqrt(s.sq_h_m2 / double(s.rows))) : json(nullptr);
  j["vertical_rmse_m"] = s.rows ? num_or_null(std::sqrt(s.sq_v_m2 / double(s.rows))) : json(nullptr);
  return j;
}

ScoredTrack foot_track(const rec::Recording& rec, const EvalResult& out, int f) {
  return {out.feet[f].pos_world_m, rec.feet[f].gt_pos_m};
}

// The body (mean of both feet) as score_body scores it.
ScoredTrack body_track(const rec::Recording& rec, const EvalResult& out) {
  ScoredTrack b;
  const size_t n = out.feet[0].pos_world_m.size();
  b.est.resize(n);
  b.truth.resize(n);
  for (size_t k = 0; k < n; ++k) {
    b.est[k] = 0.5 * (out.feet[0].pos_world_m[k] + out.feet[1].pos_world_m[k]);
    b.truth[k] = 0.5 * (rec.feet[0].gt_pos_m[k] + rec.feet[1].gt_pos_m[k]);
  }
  return b;
}

// Why the motions cannot be scored (empty: they can); the scored track's
// first row in `from`, whether it is the body in `body`.
std::string unscorable(const rec::Recording& rec, const EvalResult& out, const TruthMotion& motion, size_t& from,
                       bool& body) {
  if (!motion.present) return std::string("no ") + kColumn + " column (the simulator's truth of the motion in progress)";
  if (!motion.problem.empty()) return motion.problem;
  body = rec.two_feet && out.feet[0].present && out.feet[1].present;
  from = 0;
  for (int f = 0; f < 2; ++f) {
    if (!out.feet[f].present) continue;
    if (!rec.feet[f].has_truth_pos || out.feet[f].pos_world_m.size() != rec.rows)
      return "no position truth of every foot";
    if (out.feet[f].align_index < 0) return "a foot never aligned";
    from = std::max(from, size_t(out.feet[f].align_index));
  }
  return "";
}

}  // namespace

TruthMotion read_truth_motion(const rec::Recording& rec) {
  TruthMotion tm;
  tm.present = rec.has_truth_motion;
  if (!tm.present) return tm;
  if (rec.gt_motion.size() != rec.rows) {
    tm.problem = std::string("the ") + kColumn + " column's " + std::to_string(rec.gt_motion.size()) +
                 " rows do not match the recording's " + std::to_string(rec.rows);
    return tm;
  }
  tm.codes.resize(rec.rows);
  for (size_t r = 0; r < rec.rows; ++r) {
    const double v = rec.gt_motion[r];
    // nan (or anything not a code): the row's motion is unknown, counted.
    tm.codes[r] = std::isfinite(v) && v >= 0 && v < 1e6 && v == std::floor(v) ? int(v) : -1;
  }
  return tm;
}

void put_motion_figures(const rec::Recording& rec, const EvalResult& out, const TruthMotion& motion, json& m) {
  size_t from = 0;
  bool body = false;
  std::string note = unscorable(rec, out, motion, from, body);
  const std::vector<int>& codes = motion.codes;
  json motions = nullptr, segments = json::array();
  size_t unlabelled = 0;
  if (note.empty()) {
    for (size_t k = from; k < codes.size(); ++k) unlabelled += codes[k] < 0;
    const int only = out.feet[0].present ? 0 : 1;
    const auto sums = motion_sums(rec, body ? body_track(rec, out) : foot_track(rec, out, only), codes, from, segments);
    std::map<int, MotionSums> foot_sums[2];
    json foot_segments;  // the same segments: not reported twice
    if (body)
      for (int f = 0; f < 2; ++f) foot_sums[f] = motion_sums(rec, foot_track(rec, out, f), codes, from, foot_segments);
    const auto names = motion_names(rec);
    motions = json::object();
    for (const auto& [code, s] : sums) {
      json j = sums_json(s);
      j["code"] = code;
      if (body)
        for (int f = 0; f < 2; ++f) j["feet"][kFootNames[f]] = sums_json(foot_sums[f].at(code));
      motions[name_of(names, code)] = j;
    }
    for (json& seg : segments) seg["motion"] = name_of(names, seg["code"].get<int>());
    if (sums.empty()) note = "no scored row has a motion code";
  }
  m["motions"] = note.empty() ? motions : json(nullptr);
  m["motion_segments"] = note.empty() ? segments : json(nullptr);
  m["motions_note"] = note.empty() ? json(nullptr) : json(note);
  m["motions_unlabelled_rows"] = unlabelled;
}

}  // namespace magstride::eval
