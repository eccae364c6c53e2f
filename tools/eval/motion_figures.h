// The error per motion on the simulator's walks: how much of the track's
// error each motion (stand, walk, stairs, crawl, ladder, kneel, run) adds,
// from the truth column `gt_motion` (the code of the motion in progress per
// row; the sidecar's `motion_codes` names them). docs/evaluation.md defines
// every figure.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "host/recording/recording.h"
#include "tools/eval/evaluation.h"

namespace magstride::eval {

// The simulator's codes (tools/sim), for a sidecar without `motion_codes`.
inline constexpr const char* kMotionNames[] = {"stand", "walk",      "stairs_up",   "stairs_down", "run",
                                               "crawl", "ladder_up", "ladder_down", "kneel"};

// A motion's growth per metre (…_growth_pct) is null below this truth
// distance: over a stand or a kneel the horizontal path is sway.
inline constexpr double kMotionMinDistanceForPct_m = 1.0;
// Its vertical growth per metre of rise (stairs, ladders) is null below this
// truth rise: a level walk's feet bob, they do not climb.
inline constexpr double kMotionMinRiseForPct_m = 0.5;

// The recording's `gt_motion` column (Recording::gt_motion): one code per
// row (-1 where it is not a whole number >= 0: unlabelled); `present` false
// when the file has no such column. Where it does not match the rows (a
// recording changed in memory), `problem` says so and the figures are not
// scored: the rest of the evaluation does not depend on them.
struct TruthMotion {
  bool present = false;
  std::vector<int> codes;
  std::string problem;
};
TruthMotion read_truth_motion(const rec::Recording& rec);

// Puts into `m` (after the tracks are scored, pos_world_m set):
// `motions`: per motion name, over its contiguous segments from the scored
// track's first aligned row: segments, rows, duration_s, distance_m,
// rise_m, horizontal/vertical_error_growth_m and _pct,
// vertical_error_growth_per_rise_pct, vertical_error_change_m,
// horizontal/vertical_rmse_m, and per foot (`feet`) where the run has two;
// null when there is nothing to score. `motion_segments`: the scored
// track's segments in order ({motion, code, start_s, duration_s, distance_m,
// rise_m, horizontal_error_growth_m, vertical_error_change_m}), null likewise.
// `motions_note`: null where scored, else why not.
// `motions_unlabelled_rows`: scored rows without a code.
void put_motion_figures(const rec::Recording& rec, const EvalResult& out, const TruthMotion& motion,
                        nlohmann::json& m);

}  // namespace magstride::eval
