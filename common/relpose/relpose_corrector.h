// How the magnet fit enters the navigation of the two feet.
//
// Shared frame: the magnet fit relates the two feet, so both must navigate in
// one frame. When both feet are first aligned and still, the left (magnet)
// foot's state is moved into the right foot's navigation frame assuming the
// donning pose: feet side by side and parallel, initial_offset_m apart (in the
// right sensor's heading frame). The fits correct what that assumption got
// wrong (the sensors' mounting yaw, the real spacing).
//
// Segments: while the right (magnetometer) foot stands, every magnetometer
// sample is buffered with both feet's poses; at its stance end the fit runs
// (METHOD.md step 3: at the end of the non-magnet foot's zero-velocity phase
// the magnet foot is corrected). Step 4, the opposite case: while the left
// (magnet) foot stands, the magnetometer swings past it; at the left stance
// end the same fit (its ambient now R_s' e + o, SegmentKind::kSensorMoving)
// corrects the magnetometer foot relative to the magnet foot. With both, each
// swing is bracketed by a fit against the standing foot, so a foot's swing
// error is measured and removed instead of only the difference of the two
// feet's errors (docs/relpose-fit.md, "Step 4").
//
// Modes:
//   patent  the magnet foot is moved by T_c and rotated by C_c (about the
//           segment's first magnet position), as the document writes it;
//   fused   T_c/C_c with the fit's covariance is a measurement of the
//           difference of the two feet's pose errors, gated by a chi-square
//           test on the innovation; both feet take their share by their
//           covariances (fused_both_feet; no joint filter: the
//           cross-covariance is not kept).
//
// Scheduling: a fit costs ~100x a navigation step, so the firmware cannot run
// it inside the fixed-rate step without making samples late. With
// apply_delay_samples > 0 the segment is handed over at the stance end (a
// copy into a second buffer), the fit runs wherever the caller chooses
// (run_pending_fit(): a lower-priority context on the MCU; inside the step
// when fit_in_step, offline), and its correction is applied exactly
// apply_delay_samples steps after the stance end (a searched segment's:
// search_delay_factor times that, or at the next segment's end if sooner). The result is therefore the
// same wherever and however fast the fit ran, as long as it finished in time;
// a fit that did not is dropped and counted (late), never applied late.
#pragma once

#include <atomic>
#include <cstdint>

#include "common/eigen.h"
#include "common/nav/foot_navigator.h"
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
  // Fused mode: both feet take their share of each correction (see apply()).
  bool fused_both_feet = true;
  // Patent mode, step 4: also turn the magnetometer foot by the fit's yaw.
  bool patent_step4_yaw = false;
  // Patent mode: a fit's heading is shared by both feet (see apply()).
  bool patent_share_heading = false;
  // 0: fit and apply at the stance end, in the step. > 0: see "Scheduling".
  int apply_delay_samples = 0;
  // A searched segment's fit (~3 fits' work, above) is applied this many
  // times apply_delay_samples after its stance end, so that its share of the
  // CPU stays that of one fit (docs/firmware.md, budgets). Step 4 is not run
  // while searching, so the next segment to fit ends a stride later, after
  // the delay (3 x 80 samples at 400 Hz: 0.6 s; a fast stride is 0.75 s).
  int search_delay_factor = 3;
  bool fit_in_step = true;  // with a delay: run the fit inside step() anyway
  RelPoseFitConfig<T> fit;

  // Every member, for the double -> float configuration (the firmware's):
  // a member added above must be added here (CastConfig test).
  template <typename U>
  RelPoseConfig<U> cast() const {
    RelPoseConfig<U> o;
    o.mode = mode;
    o.magnet_pos_left_body_m = magnet_pos_left_body_m.template cast<U>();
    o.C_left_body_from_magnet = C_left_body_from_magnet.template cast<U>();
    o.magnetometer_pos_right_body_m = magnetometer_pos_right_body_m.template cast<U>();
    o.magnet_moment_Am2 = U(magnet_moment_Am2);
    o.initial_offset_m = initial_offset_m.template cast<U>();
    o.initial_pos_sigma_m = U(initial_pos_sigma_m);
    o.initial_yaw_sigma_rad = U(initial_yaw_sigma_rad);
    o.initial_relative_yaw_rad = U(initial_relative_yaw_rad);
    o.gate_chi2 = U(gate_chi2);
    o.max_correction_m = U(max_correction_m);
    o.max_correction_rad = U(max_correction_rad);
    o.reacquire_correction_m = U(reacquire_correction_m);
    o.max_feet_apart_m = U(max_feet_apart_m);
    o.search_step_m = U(search_step_m);
    o.search_steps = search_steps;
    o.search_cross_steps = search_cross_steps;
    o.search_heading_step_rad = U(search_heading_step_rad);
    o.search_heading_steps = search_heading_steps;
    o.search_heading_max_reach_m = U(search_heading_max_reach_m);
    o.search_starts_per_segment = search_starts_per_segment;
    o.search_coarse_iterations = search_coarse_iterations;
    o.search_after_failures = search_after_failures;
    o.sensor_swing_fits = sensor_swing_fits;
    o.fused_both_feet = fused_both_feet;
    o.patent_step4_yaw = patent_step4_yaw;
    o.patent_share_heading = patent_share_heading;
    o.apply_delay_samples = apply_delay_samples;
    o.search_delay_factor = search_delay_factor;
    o.fit_in_step = fit_in_step;
    o.fit = fit.template cast<U>();
    return o;
  }
};

struct RelPoseCounters {
  uint32_t fits = 0, applied = 0, rejected_fit = 0, rejected_gate = 0, rejected_size = 0;
  uint32_t late = 0;  // deferred fits not finished by their apply step (dropped)
  uint32_t busy = 0;  // segments dropped because the previous fit was still running
  uint32_t searched = 0;  // segments searched after an outage (several fits each)
  uint32_t swing_fits = 0, swing_applied = 0;  // step 4's share of fits / applied
  uint32_t by_status[5] = {0, 0, 0, 0, 0};  // indexed by FitStatus
};

template <typename T>
class RelPoseCorrector {
 public:
  explicit RelPoseCorrector(const RelPoseConfig<T>& config);

  // Called once per pipeline step with both feet's outputs for the same
  // sample and that sample's magnetometer reading (valid false if none).
  // May change either foot's state. Returns the fit result when a fit ran.
  // mag_age_us: how long before the outputs' instant the reading was taken
  // (PipelineInput::mag_age_us); both feet's poses are interpolated back to
  // it between the previous step's and this step's states.
  bool step(FootNavigator<T>& left, FootNavigator<T>& right, const FootOutput<T>& out_left,
            const FootOutput<T>& out_right, const Vec3<T>& mag_uT, bool mag_valid, int32_t mag_age_us,
            RelPoseFitResult<T>* result);

  // The deferred fit (apply_delay_samples > 0): true if one was waiting and
  // has now been computed. Safe to call from a context that step() preempts
  // (single core): it touches only the handed-over segment and the result.
  bool run_pending_fit();
  bool fit_pending() const { return handoff_.load(std::memory_order_acquire) == kQueued; }

  // A foot lost its IMU: the next few fits may move it by up to
  // reacquire_correction_m (the size gate would refuse what the gap did).
  // The same holds for the first fits after the frames are merged.
  // Both drop the segment being collected and cancel a deferred correction
  // still due: they hold the magnet foot's poses from before the outage,
  // which the restart does not continue (a fit queued before the outage and
  // applied after the restart moved the foot by a stale lever, and its
  // covariance then gated the right fits out).
  void note_gap() {
    reacquire_fits_ = 3;
    searching_ = true;
    note_restart();
  }
  // The magnet foot restarted after its outage (FootOutput::restarted).
  void note_restart() {
    anchor_stale_ = true;
    have_prev_ = false;
    other_foot_ = -1;
    segment_.clear();
    swing_segment_.clear();
    due_in_ = -1;  // a running deferred fit finishes into nothing (dropped as late)
  }
  bool searching() const { return searching_; }

  bool merged() const { return merged_; }
  const RelPoseCounters& counters() const { return counters_; }

 private:
  enum Handoff : uint8_t { kIdle = 0, kQueued = 1, kDone = 2 };
  bool step_at(FootNavigator<T>& left, FootNavigator<T>& right, const FootOutput<T>& oL, const FootOutput<T>& oR,
               const Vec3<T>& mag_uT, bool mag_valid, T back_fraction, RelPoseFitResult<T>* result);
  // A foot's pose back_fraction of the way from this step's state to the
  // previous step's (the reading's instant).
  void pose_back(int foot, const NavState<T>& now, T back_fraction, Vec3<T>& pos, Mat3<T>& C) const;
  void merge_frames(FootNavigator<T>& left, const FootNavigator<T>& right);
  // search_reach_m: how far a searched fit may have moved the foot (0 unless
  // searched).
  void apply(FootNavigator<T>& left, FootNavigator<T>& right, SegmentKind kind, const RelPoseFitResult<T>& r,
             bool searched, T search_reach_m);
  // How a foot at lever (from the pivot p_0) moves when turned by A: under G
  // (A = C_c, then + T_c) or under G^-1 (- T_c, then A = C_c').
  static Vec3<T> foot_move(const Vec3<T>& lever, const Vec3<T>& T_c, const Mat3<T>& A, bool inverse);
  // The pose error of a foot at q implied by the fit (moved by G, or by G^-1
  // when inverse), and its Jacobian with respect to [T_c; rot].
  static void pose_measurement(const RelPoseFitResult<T>& r, const Vec3<T>& q, bool inverse,
                               Eigen::Matrix<T, 6, 1>& z, Eigen::Matrix<T, 6, 6>& G);
  // How far along the travel the search reaches.
  T search_reach_m() const { return T(config_.search_steps) * config_.search_step_m; }
  // heading_reach: heading_reach_m() of a searched segment, at the magnet
  // foot where the correction is measured (the stance end).
  void finish(FootNavigator<T>& left, FootNavigator<T>& right, SegmentKind kind, const RelPoseFitResult<T>& r,
              bool searched, T heading_reach, RelPoseFitResult<T>* result);
  // The deferred fit's apply step: its correction lands if the fit is done
  // (true), else it is counted late. Either way nothing is due any more.
  bool land_pending(FootNavigator<T>& left, FootNavigator<T>& right, RelPoseFitResult<T>* result);
  // The fit's correction as a move of the corrected foot (at lever_left_m_ or
  // lever_right_m_ by kind).
  Vec3<T> correction_move(SegmentKind kind, const RelPoseFitResult<T>& r) const;
  // anchor_m: the magnet foot where the lock last held (the heading starts'
  // pivot).
  RelPoseFitResult<T> run_fit(const SegmentBuffer<T>& seg, bool search, int cursor, const Vec3<T>& anchor_m) const;
  int search_pattern_size() const {
    return 2 * (config_.search_steps + config_.search_cross_steps + config_.search_heading_steps);
  }
  // The pattern's entry e: its kind (0 along, 1 across, 2 heading) and rank
  // (1..), pairs of opposite signs, ranks interleaved, nearest first.
  void search_entry(int e, int& kind, int& rank, T& sign) const;
  // How far a heading start may move the magnet foot standing at foot_m: the
  // largest turn's lever from the anchor, at most search_heading_max_reach_m.
  T heading_reach_m(const Vec3<T>& foot_m, const Vec3<T>& anchor_m) const {
    const T dx = foot_m.x() - anchor_m.x(), dy = foot_m.y() - anchor_m.y();
    const T r = T(config_.search_heading_steps) * config_.search_heading_step_rad * std::sqrt(dx * dx + dy * dy);
    return r < config_.search_heading_max_reach_m ? r : config_.search_heading_max_reach_m;
  }
  // The magnet's position on the left foot (the fit's pivot is a magnet
  // position; the anchor is kept as one too).
  Vec3<T> magnet_pos_m(const FootNavigator<T>& left) const {
    return left.state().pos_n_m + left.state().q_nav_from_body * config_.magnet_pos_left_body_m;
  }

 public:
  // The T_c that starts a fit with the magnet foot's track turned by yaw_rad
  // about anchor_m, given the fit's model p = pivot + Rz (p_i - pivot) + T_c:
  // T_c = (I - Rz) (anchor - pivot), horizontal.
  static Vec3<T> heading_start_T_c(const Vec3<T>& anchor_m, const Vec3<T>& pivot_m, T yaw_rad) {
    const Vec3<T> lever(anchor_m.x() - pivot_m.x(), anchor_m.y() - pivot_m.y(), T(0));
    return lever - RelPoseFit<T>::heading_turn(yaw_rad) * lever;
  }

 private:
  // Where the next searched segment starts in the pattern (step context).
  int take_search_cursor() {
    const int c = search_cursor_;
    const int n = search_pattern_size();
    if (n > 0) search_cursor_ = (search_cursor_ + config_.search_starts_per_segment) % n;
    return c;
  }

  RelPoseConfig<T> config_;
  RelPoseFit<T> fit_;
  SegmentBuffer<T> segment_{SegmentKind::kSensorStill};
  SegmentBuffer<T> swing_segment_{SegmentKind::kSensorMoving};
  bool merged_ = false;
  RelPoseCounters counters_;
  // Deferred fit: written by step() only while kIdle, by run_pending_fit()
  // only while kQueued.
  SegmentBuffer<T> pending_;
  RelPoseFitResult<T> pending_result_;
  std::atomic<uint8_t> handoff_{kIdle};
  int32_t due_in_ = -1;  // steps until the pending correction is applied
  int reacquire_fits_ = 0;
  bool searching_ = false;        // after an outage or a lost lock, until a fit is applied
  int failures_in_row_ = 0;
  bool pending_search_ = false;   // searching_ when the pending segment was queued
  int pending_cursor_ = 0;        // and where in the pattern its search starts
  // The magnet where the lock last held: at donning, at each landed step-3
  // fit, after either foot restarts from an outage (anchor_stale_: taken at
  // the next step, once the pipeline has placed the foot);
  // pending_anchor_m_ the anchor when the pending segment was queued.
  Vec3<T> anchor_m_ = Vec3<T>::Zero(), pending_anchor_m_ = Vec3<T>::Zero();
  T pending_heading_reach_m_ = T(0);
  bool anchor_stale_ = false;
  int search_cursor_ = 0;
  // Both feet at the queued stance end, and at the stance end whose fit is
  // being applied (where the correction's rotation acts about).
  Vec3<T> pending_left_pos_m_ = Vec3<T>::Zero(), pending_right_pos_m_ = Vec3<T>::Zero();
  Vec3<T> lever_left_m_ = Vec3<T>::Zero(), lever_right_m_ = Vec3<T>::Zero();
  // The other foot's share of the last fused correction, due next step.
  int other_foot_ = -1;
  Eigen::Matrix<T, 6, 1> other_z_ = Eigen::Matrix<T, 6, 1>::Zero();
  Eigen::Matrix<T, 6, 6> other_R_ = Eigen::Matrix<T, 6, 6>::Zero();
  // Both feet's states at the previous step (after its corrections).
  bool have_prev_ = false;
  int64_t prev_time_us_ = 0;
  Vec3<T> prev_pos_m_[2] = {Vec3<T>::Zero(), Vec3<T>::Zero()};
  Quat<T> prev_q_[2] = {Quat<T>::Identity(), Quat<T>::Identity()};
};

extern template class RelPoseCorrector<float>;
extern template class RelPoseCorrector<double>;

}  // namespace magstride
