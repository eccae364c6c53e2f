#include "tools/eval/fit_truth.h"

#include <cmath>
#include <string>

#include "common/eigen.h"

namespace magstride::eval {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using nlohmann::json;

constexpr size_t kBandCount = sizeof(kFitTruthBands_m) / sizeof(kFitTruthBands_m[0]);
constexpr double kScoredUpTo_m = 0.5;

struct Sums {
  size_t n = 0;
  double sq_m2 = 0, sq_deg2 = 0, height_m = 0;
  void add(const Vector3d& e_m, double e_deg) {
    ++n;
    sq_m2 += e_m.squaredNorm();
    sq_deg2 += e_deg * e_deg;
    height_m += e_m.z();
  }
};

json rms_or_null(double sum_sq, size_t n) { return n ? json(std::sqrt(sum_sq / double(n))) : json(nullptr); }

// The true distance from the magnet (left boot) to the magnetometer (right
// boot) at row k.
double true_separation_m(const rec::Recording& rec, const RelPoseConfig<double>& g, size_t k) {
  const auto& L = rec.feet[0];
  const auto& R = rec.feet[1];
  const Vector3d magnet = L.gt_pos_m[k] + L.gt_q_world_from_body[k] * g.magnet_pos_left_body_m;
  const Vector3d sensor = R.gt_pos_m[k] + R.gt_q_world_from_body[k] * g.magnetometer_pos_right_body_m;
  return (magnet - sensor).norm();
}

// One row of a fit's segment: the translation error (corrected left-minus-
// right against the truth's, world frame) and the rotation error, deg.
void row_errors(const rec::Recording& rec, const EvalResult& out, const FitRecord& fr, bool track_yaw, size_t k,
                Vector3d& e_m, double& e_deg) {
  const Matrix3d C = quat_from_rotvec<double>(fr.rot_c_rad).toRotationMatrix();
  // The track turns as the fit modelled it; the attitude by all of C_c.
  const Matrix3d C_track =
      track_yaw ? Matrix3d(Eigen::AngleAxisd(fr.rot_c_rad.z(), Vector3d::UnitZ())) : C;
  const Vector3d lever = out.feet[0].pos_world_m[k] - fr.pivot_m;
  const Vector3d left_corrected = fr.pivot_m + C_track * lever + fr.T_c_m;
  const Vector3d rel_true = rec.feet[0].gt_pos_m[k] - rec.feet[1].gt_pos_m[k];
  e_m = (left_corrected - out.feet[1].pos_world_m[k]) - rel_true;
  const Matrix3d& W = out.world_from_shared_nav;
  const Matrix3d RL = C * W * out.feet[0].q_nav_from_body[k].toRotationMatrix();
  const Matrix3d RR = W * out.feet[1].q_nav_from_body[k].toRotationMatrix();
  const Matrix3d rel_att_true = (rec.feet[0].gt_q_world_from_body[k].conjugate() * rec.feet[1].gt_q_world_from_body[k])
                                    .toRotationMatrix();
  e_deg = Eigen::AngleAxisd((RL.transpose() * RR).transpose() * rel_att_true).angle() * 180.0 / M_PI;
}

// Why the fits cannot be scored against the truth (empty: they can).
std::string unscorable(const rec::Recording& rec, const EvalResult& out) {
  if (!rec.two_feet || !rec.feet[0].has_truth_att || !rec.feet[1].has_truth_att || !rec.feet[0].has_truth_pos ||
      !rec.feet[1].has_truth_pos)
    return "no truth of both feet's poses (the simulator's)";
  if (out.merge_index < 0) return "the feet never shared a frame (no lock)";
  return "";
}

json bands_json(const Sums bands[]) {
  json list = json::array();
  for (size_t b = 0; b < kBandCount; ++b) {
    const Sums& s = bands[b];
    list.push_back({{"band_m", {kFitTruthBands_m[b][0], kFitTruthBands_m[b][1]}},
                    {"n", s.n},
                    {"rms_m", rms_or_null(s.sq_m2, s.n)},
                    {"rms_deg", rms_or_null(s.sq_deg2, s.n)},
                    {"height_mean_m", s.n ? json(s.height_m / double(s.n)) : json(nullptr)}});
  }
  return list;
}

}  // namespace

void put_fit_truth_scores(const rec::Recording& rec, const EvalResult& out, const RelPoseConfig<double>& relpose,
                          json& m) {
  std::string note = unscorable(rec, out);
  Sums all, bands[kBandCount];
  size_t fits = 0, non_finite_rows = 0;
  if (note.empty()) {
    const size_t merge = size_t(out.merge_index);
    for (const FitRecord& fr : out.fit_log) {
      // Step 3 only (kind 0), in the truth's frame, its segment inside the shared frame.
      if (!fr.applied || fr.kind != 0 || !fr.world || fr.segment_start < 0 || size_t(fr.segment_start) < merge)
        continue;
      ++fits;
      for (size_t k = size_t(fr.segment_start); k < size_t(fr.index); ++k) {
        const double sep_m = true_separation_m(rec, relpose, k);
        if (!(sep_m <= kScoredUpTo_m)) continue;
        Vector3d e_m;
        double e_deg = 0;
        row_errors(rec, out, fr, relpose.fit.track_turns_about_vertical, k, e_m, e_deg);
        if (!e_m.allFinite() || !std::isfinite(e_deg)) {
          ++non_finite_rows;  // counted, not scored
          continue;
        }
        all.add(e_m, e_deg);
        for (size_t b = 0; b < kBandCount; ++b)
          if (sep_m >= kFitTruthBands_m[b][0] && (sep_m < kFitTruthBands_m[b][1] || b + 1 == kBandCount))
            bands[b].add(e_m, e_deg);
      }
    }
    if (fits == 0) note = "no applied step-3 fit";
    else if (all.n == 0) note = "no fit row within 0.5 m";
  }
  m["relative_fit_error_m"] = rms_or_null(all.sq_m2, all.n);
  m["relative_fit_error_deg"] = rms_or_null(all.sq_deg2, all.n);
  m["relative_fit_error_bands"] = note.empty() ? bands_json(bands) : json(nullptr);
  m["relative_fit_error_rows"] = all.n;
  m["relative_fit_error_fits"] = fits;
  m["relative_fit_error_non_finite_rows"] = non_finite_rows;
  m["relative_fit_error_note"] = note.empty() ? json(nullptr) : json(note);
}

}  // namespace magstride::eval
