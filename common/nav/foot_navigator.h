// Navigation of one foot: alignment, strapdown, stance detection, ZUPT filter.
//
// Push API (as PX4's EKF2): step() takes one sample and returns the foot's state
// and stance event at that sample. No allocation, bounded work per call.
//
// Alignment: the first still period gives roll and pitch (from the mean
// specific force) and the gyro bias (from the mean rate, only where the rate's
// spread in the window says the foot was truly still: see
// align_gyro_sd_max_radps). It completes when the
// period has lasted align_us, or when the foot starts moving after at least
// align_min_us of stillness (real recordings often start walking within half a
// second; the filter refines tilt and bias at every stance after). Heading
// is not observable, so the frame is chosen such that the sensor's x axis,
// projected on the horizontal plane, points along the navigation frame's +x.
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/nav/error_state_filter.h"
#include "common/nav/clip_repair.h"
#include "common/nav/stance_segmenter.h"
#include "common/nav/strapdown.h"
#include "common/nav/zero_velocity_detector.h"

namespace magstride {

template <typename T>
struct FootNavConfig {
  StrapdownConfig<T> strapdown;
  DetectorConfig<T> detector;
  StanceSegmenterConfig stance;
  ClipRepairConfig<T> clip;  // off by default (every level 0)
  FilterNoise<T> noise;
  int64_t align_us = 1000000;
  int64_t align_min_us = 200000;
  // The window's mean rate becomes the initial gyro bias only when no axis
  // spreads by more than this (standard deviation over the window); otherwise
  // the bias starts at zero. A "still" window that a detector accepted can
  // hold a foot that shuffles: PyShoe's Vicon trials start with windows whose
  // rate spreads 0.05-0.13 rad/s (the sensor's own noise: 0.0085) and whose
  // mean reaches 0.09 rad/s, which, frozen into the bias by its tight prior,
  // turned 0.014 m ARMSE into 0.105 m on 2017-11-22-11-28-39. 0.012 rad/s is
  // 1.4x the noisiest sensor in shared/data (3DM-GX5-25 at 200 Hz); the
  // simulator's ADIS16470 at 400 Hz spreads ~0.002.
  T align_gyro_sd_max_radps = T(0.012);
  // Off by default: the zero-angular-rate update helps on the simulator's
  // perfectly still stances but hurts on real feet, whose stance is never
  // rotation-free (OpenShoe loops: 0.4 % without, several % with).
  bool zero_rate_update = false;
  // Centred detector window (OpenShoe's convention): the still decision for a
  // sample uses (span-1)/2 samples after it, so the output lags the input by
  // that many samples (span = the longer of the detector's windows: 5 samples,
  // 12.5 ms, at 400 Hz with the 30 ms fast-gait window). A trailing window has
  // no lag but applies ZUPTs to the first, slow samples of heel-off.
  bool detector_centered = true;
  // Rocker ZUPT. A foot the detector calls still is not always still: in
  // terminal stance the heel rises while the foot still bears weight, the
  // foot turning about the forefoot (Perry's forefoot rocker), slowly enough
  // to pass the detector. The sensor then moves at rate x lever; a plain ZUPT
  // loses that rise every stride and the track sinks and shortens. With the
  // lever set (from the sensor to the forefoot's ground contact, body axes,
  // m: the boot's geometry), a stance sample's expected velocity is
  // `C (L x w)` instead of zero once the stance has reached foot-flat (the
  // body rate first below rocker_flat_rate_radps); before that the foot
  // comes down about the heel (the heel rocker), where the forefoot lever
  // is wrong, and the plain ZUPT is kept. Measured: the forefoot lever over
  // the whole stance made the real OpenShoe loops' 3-D closure worse (0.67 ->
  // 1.1 m), from foot-flat on better (0.34 m); a heel lever before foot-flat
  // did not help them either (docs/navigation.md). Zero (the default) is
  // the plain ZUPT: a recording whose boot geometry is not known keeps it.
  Vec3<T> forefoot_lever_b_m = Vec3<T>::Zero();
  T rocker_flat_rate_radps = T(0.1);
  // Floor-level prior (0 = off). Firefighters' floors are level: a stance
  // that starts within floor_step_m of the floor this foot last stood on is
  // on that floor, and its height is measured as the floor's (noise
  // floor_sigma_m), which also corrects the vertical velocity, tilt and
  // accelerometer bias through their correlations. A stance further away
  // (a stair, a rung, a box) starts a new floor at its own height.
  T floor_step_m = T(0.08);
  T floor_sigma_m = T(0.01);
  // The restart after a gap (an outage or a time rebase) adds to the frozen
  // state's covariance: half a stride of position, walking speed, a few
  // degrees of heading; and a few degrees of tilt, since the levelling used
  // one sample of a foot just come to rest, for the stance's ZUPTs to refine.
  T restart_pos_sigma_m = T(0.4);
  T restart_vel_sigma_mps = T(1.5);
  T restart_yaw_sigma_rad = T(0.05);
  T restart_tilt_sigma_rad = T(0.05);
};

template <typename T>
struct FootOutput {
  int64_t time_us = 0;     // of the sample this output is about (see delay())
  bool valid = false;      // false while the detector's look-ahead fills, or for a skipped sample
  NavState<T> state;
  bool aligned = false;
  bool still = false;      // the detector's raw flag
  bool in_stance = false;  // after the minimum-duration rule
  StanceEvent event = StanceEvent::kNone;
  bool restarted = false;  // the restart after an IMU outage happened at this sample
};

struct FootCounters {
  uint32_t samples = 0;
  uint32_t gaps = 0;  // IMU outages restarted across (note_gap)
  uint32_t zero_dt = 0;      // repeated timestamps: sample skipped
  uint32_t negative_dt = 0;  // time going backwards: sample skipped
  uint32_t zupts = 0;
};

template <typename T>
class FootNavigator {
 public:
  explicit FootNavigator(const FootNavConfig<T>& config);

  FootOutput<T> step(const ImuSample<T>& sample);
  // The same with the still decision given from outside (reference labels in
  // an evaluation, e.g. PyShoe's optimal-threshold labels); the detector still
  // runs so that its statistic and delay stay as usual.
  FootOutput<T> step(const ImuSample<T>& sample, bool still_override);
  // Samples between the newest input and the sample an output is about: the
  // clip repair's delay plus half the centred detector window. Both
  // feet of a NavPipeline must have the same (the pipeline pairs their
  // outputs sample for sample and delays the magnetometer by the right's).
  int delay() const { return delay_; }
  static constexpr int kMaxDelay = ClipRepair<T>::kCapacity + ZeroVelocityDetector<T>::kMaxWindow / 2;
  const ClipCounters& gyro_clip_counters() const { return clip_repair_.gyro_counters(); }
  const ClipCounters& accel_clip_counters() const { return clip_repair_.accel_counters(); }

  // The IMU was lost (a link outage) after the last sample given; the next
  // one comes after the gap. Nothing is integrated across it: the foot
  // restarts at rest at its first stance after the gap (before that
  // its velocity is unknown: it may be mid-swing), moved by `shift_m` (the
  // caller's best guess of how far it went, e.g. the other foot's
  // displacement meanwhile; the output's `restarted` lets the caller place
  // it better), with its position, velocity and heading uncertainty opened
  // up to match.
  // dyaw_rad turns its heading likewise (the other foot's turn meanwhile,
  // relative to the two feet's last common stance).
  void note_gap(const Vec3<T>& shift_m, T dyaw_rad);
  // The input's clock restarted (the sample screen saw the time continue
  // from a sample stamped before the last): after note_gap, so that the
  // next sample, earlier than the last, is taken as the first after the gap.
  void note_time_rebase();
  // The numeric guard's recovery (NavPipeline): back to `good` and its
  // covariance (a state that passed the guard, at rest), then restarted at
  // the first stance as across a gap.
  void restart_from(const NavState<T>& good, const typename ErrorStateFilter<T>::Cov& good_P);

  const NavState<T>& state() const { return state_; }
  NavState<T>& mutable_state() { return state_; }
  // The detector after the last step: its statistic and threshold are those
  // of the still decision in that step's output (an evaluation's trace).
  const ZeroVelocityDetector<T>& detector() const { return detector_; }
  const ErrorStateFilter<T>& filter() const { return filter_; }
  ErrorStateFilter<T>& mutable_filter() { return filter_; }
  const FootCounters& counters() const { return counters_; }
  bool aligned() const { return aligned_; }
  // Whether the alignment took its window's mean rate as the gyro bias.
  bool gyro_bias_from_alignment() const { return gyro_bias_from_alignment_; }
  const FootNavConfig<T>& config() const { return config_; }

 private:
  void align(const ImuSample<T>& sample);
  // Roll and pitch from a still foot's specific force, heading zero (the
  // sensor's x axis, or y if x is near vertical, along +x).
  static Quat<T> level_attitude(const Vec3<T>& f_b);
  FootOutput<T> process(const ImuSample<T>& sample, bool still);
  // process()'s stages. Before the alignment: gathers still samples; true
  // when this sample ends there (out filled), false to navigate it.
  bool aligning(const ImuSample<T>& sample, FootOutput<T>& out);
  // The first standing sample after a gap: shifted, levelled, its
  // covariance widened.
  void restart_after_gap(const ImuSample<T>& sample, FootOutput<T>& out);
  // A stance sample's velocity (plain or rocker) and rate updates.
  void update_in_stance(const ImuSample<T>& sample);
  // At a stance's start: the floor-level prior, or a new floor.
  void stand_on_floor();
  FootOutput<T> step_impl(const ImuSample<T>& sample, int still_override);

  FootNavConfig<T> config_;
  Strapdown<T> strapdown_;
  ClipRepair<T> clip_repair_;
  ZeroVelocityDetector<T> detector_;
  StanceSegmenter segmenter_;
  ErrorStateFilter<T> filter_;
  NavState<T> state_;
  int detector_delay_;
  int delay_;
  ImuSample<T> fifo_[ZeroVelocityDetector<T>::kMaxWindow];
  int fifo_head_ = 0, fifo_count_ = 0;
  bool have_input_ = false;
  int64_t last_input_us_ = 0;
  FootOutput<T> last_out_;
  ImuSample<T> prev_;
  bool aligned_ = false;
  bool gyro_bias_from_alignment_ = false;
  bool gap_pending_ = false;
  bool stance_flat_ = false;  // this stance has reached foot-flat (rocker ZUPT)
  bool floor_known_ = false;  // the floor this foot last stood on (floor_step_m)
  T floor_z_m_ = T(0);
  int64_t gap_after_us_ = 0;
  Vec3<T> gap_shift_m_ = Vec3<T>::Zero();
  T gap_dyaw_rad_ = T(0);
  // Alignment accumulators, in T: sums of up to a few thousand samples of
  // O(10) values keep ~1e-6 relative precision in float, enough for tilt.
  Vec3<T> align_accel_sum_ = Vec3<T>::Zero();
  Vec3<T> align_gyro_sum_ = Vec3<T>::Zero();
  // Squared deviations from the window's first rate: the spread without the
  // cancellation of a raw sum of squares.
  Vec3<T> align_gyro_ref_ = Vec3<T>::Zero();
  Vec3<T> align_gyro_dev2_sum_ = Vec3<T>::Zero();
  int32_t align_count_ = 0;
  int64_t align_start_us_ = 0;
  FootCounters counters_;
};

extern template class FootNavigator<float>;
extern template class FootNavigator<double>;

}  // namespace magstride
