// The magnet correction's fits against the simulator's truth: how well each
// applied step-3 fit (METHOD.md step 3: the magnet foot swings past the
// standing magnetometer) recovers the feet's true relative pose.
#pragma once

#include <nlohmann/json.hpp>

#include "common/relpose/relpose_config.h"
#include "host/recording/recording.h"
#include "tools/eval/evaluation.h"

namespace magstride::eval {

// Separation bands, m (the true magnet-to-magnetometer distance).
inline constexpr double kFitTruthBands_m[][2] = {{0.0, 0.2}, {0.2, 0.35}, {0.35, 0.5}};

// For every row k of each applied step-3 fit's segment (its start up to the
// row before the fit, where the track is still uncorrected), the fit's
// correction (the track turned about its pivot as the fit modelled it: by
// C_c's heading with track_yaw, else by all of C_c; then T_c) moves the left
// foot's estimated position; the corrected left-minus-right position against
// the truth's is the translation error, and the corrected relative attitude
// (C_c R_left)' R_right against the truth's the rotation error. Rows are
// banded by the true magnet-to-magnetometer separation.
// Puts into `m`: relative_fit_error_m and relative_fit_error_deg (RMS over
// the rows up to 0.5 m), relative_fit_error_bands ({band_m, n, rms_m,
// rms_deg, height_mean_m} per band), relative_fit_error_rows and _fits (what
// was scored), relative_fit_error_non_finite_rows (rows whose error came out
// non-finite: counted, not scored), and relative_fit_error_note: null where
// scored, else why the
// figures are null (no attitude truth for both feet, no shared frame, no
// applied step-3 fit, no row within 0.5 m).
void put_fit_truth_scores(const rec::Recording& rec, const EvalResult& out, const RelPoseConfig<double>& relpose,
                          nlohmann::json& m);

}  // namespace magstride::eval
