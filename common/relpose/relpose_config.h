// The magnet correction's settings (RelPoseCorrector and its parts).
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/relpose/relpose_fit.h"

namespace magstride {

enum class CorrectionMode : uint8_t { kClassical = 0, kPatent = 1, kFused = 2, kChain = 3 };

template <typename T>
struct RelPoseConfig {
  CorrectionMode mode = CorrectionMode::kClassical;
  Vec3<T> magnet_pos_left_body_m = Vec3<T>::Zero();
  Mat3<T> C_left_body_from_magnet = Mat3<T>::Identity();  // magnet frame z = moment axis
  Vec3<T> magnetometer_pos_right_body_m = Vec3<T>::Zero();  // sensor axes = right IMU axes
  T magnet_moment_Am2 = T(0);
  Vec3<T> initial_offset_m = Vec3<T>(T(0), T(0.2), T(0));  // left IMU in the right heading frame
  T initial_pos_sigma_m = T(0.10);  // the donning pose is a guess to a shoe width
  T initial_yaw_sigma_rad = T(0.06);
  // The left foot's heading minus the right's at donning (0: parallel).
  T initial_relative_yaw_rad = T(0);
  T gate_chi2 = T(22.46);  // 6 dof, p = 0.999
  // Corrections larger than the feet can drift apart in one step are not
  // believed, whatever the fit's covariance says (both modes).
  T max_correction_m = T(0.10);
  T max_correction_rad = T(0.15);
  T reacquire_correction_m = T(0.6);
  // One person's feet: a stance start lies within a step of where the other
  // foot last stood (a running step is ~1.5 m). Further, while the lock is
  // lost, the magnet foot's pose is wrong beyond what the search reaches
  // (+-0.8 m, +-0.12 rad): NavPipeline puts it back where it last stood
  // relative to the other foot while the lock held, and the search goes on
  // from there. Measured in a 36-minute soak (tools/soak --hours 0.6): an
  // outage restart in a turn headed the foot 15 deg off, the feet were 2 m
  // apart 6 s later and no fit landed for the rest of the shift.
  T max_feet_apart_m = T(2.0);
  // After an IMU outage the magnet foot restarts where the other foot's
  // displacement puts it, which can be a stride off (the feet are at
  // different phases): the fit, started there, sees no magnet. Until a fit
  // lands again, each segment is searched: besides the usual fit,
  // search_starts_per_segment starts from a fixed pattern (+-1..steps steps
  // along the magnet foot's travel in the segment, +-1..cross_steps across
  // it, +-1..heading_steps turns, nearest first; the next segment takes the
  // next starts, round the pattern), each search_coarse_iterations steps;
  // the lowest-rms end of those that converged or nearly did is refined by
  // one full fit, which must pass as any fit does; corrections up to
  // steps*step (or the largest turn's move, if more) + max_correction_m
  // allowed. A searched segment costs at most 2 + starts x
  // coarse/iterations full fits: with 2 starts of 3 iterations, ~3.1 fits,
  // which the CPU budget (25 % at 400 Hz) holds because their correction
  // lands search_delay_factor times later (docs/firmware.md).
  T search_step_m = T(0.2);
  int search_steps = 4;
  int search_cross_steps = 2;  // the same across the travel
  // Heading starts: the feet's relative heading off by +-1..heading_steps x
  // heading_step since the lock last held (or since donning: the IMUs'
  // mounting, the feet's toe-out) turns the magnet foot's track about where
  // it then was, and the offset across grows with every metre walked past
  // the across starts' reach (seed 218 of the firmware's fused stream, 0.084
  // rad at donning, never locked without them; 197, 0.117 rad, not even
  // with them: docs/firmware.md). A start turns the fit's C_c and moves T_c
  // to match. In the pattern after the along and across starts of the same
  // rank.
  T search_heading_step_rad = T(0.04);
  int search_heading_steps = 3;
  // The most a heading start may move the foot (the size gate, and fused
  // mode's opened position variance): without it the gate would open with
  // the distance walked since the lock, without bound in patent and chain
  // mode.
  T search_heading_max_reach_m = T(2.0);
  int search_starts_per_segment = 2;
  int search_coarse_iterations = 3;
  // The same search once this many fits in a row have not landed (a lost
  // lock, whatever lost it, or a donning guess the first fits cannot see the
  // magnet from: seed 179 of the firmware's fused stream never locked when
  // this waited for a first fit to land).
  int search_after_failures = 3;
  // METHOD.md step 4 (the magnetometer foot corrected at the magnet foot's
  // stance end). Not run while searching: the lock is unknown then. Off by
  // default: measured, it gains a little horizontally in fused mode and
  // loses in height and in patent mode (docs/relpose-fit.md, "Step 4").
  bool sensor_swing_fits = false;
  // Fused mode: both feet take their share of each correction (FusedCorrection).
  bool fused_both_feet = true;
  // Patent mode, step 4: also turn the magnetometer foot by the fit's yaw.
  bool patent_step4_yaw = false;
  // Patent mode: a fit's heading is shared by both feet (PatentCorrection).
  bool patent_share_heading = false;
  // 0: fit and apply at the stance end, in the step. > 0: see "Scheduling"
  // (relpose_corrector.h) and DeferredFit.
  int apply_delay_samples = 0;
  // Fused mode, step 3: the fit is a measurement of the magnet foot's pose
  // at its segment's strongest reading, landed through a clone of that pose
  // (PoseClone) instead of as the pose at landing (docs/relpose-fit.md,
  // "Where the correction lands").
  bool fit_clone = true;
  // A searched segment's fit (~3 fits' work, above) is applied this many
  // times apply_delay_samples after its stance end, so that its share of the
  // CPU stays that of one fit (docs/firmware.md, budgets). Step 4 is not run
  // while searching, so the next segment to fit ends a stride later, after
  // the delay (3 x 80 samples at 400 Hz: 0.6 s; a fast stride is 0.75 s).
  int search_delay_factor = 3;
  bool fit_in_step = true;  // with a delay: run the fit inside step() anyway
  RelPoseFitConfig<T> fit;
};

}  // namespace magstride
