// Repairs a gyro's clipped rate peaks before the navigation integrates them.
//
// Why: a foot's swing turns faster than some IMUs' range. The 3DM-GX5-25 of
// the PyShoe set reads flat at -9.12 .. -9.21 rad/s on its y axis for 8-12
// samples (40-60 ms) at the swing's peak in 11 of its 23 normal-gait trials
// (2017-11-22-11-36-45: 20 runs, 137 samples). Every clipped sample loses
// the rate above the clip, so the foot's pitch after the swing is short by
// a few hundredths of a radian, gravity leaks into the horizontal and the
// foot arrives with a velocity error: 0.48 m/s median at the stance starts of
// 11-36-45 against 0.06-0.1 m/s on unclipped trials (docs/navigation.md).
//
// How: an axis whose |rate| reaches `clip_radps` starts a run; when it has
// been below for two samples, the run (at most `max_run` samples long) is
// replaced by the cubic through the two samples before it and the two after
// it (Lagrange form: four points, no solve), where the cubic is beyond the
// reading with the reading's sign (the true rate is at least the clip);
// elsewhere the reading is kept. A run is passed on as read, and counted,
// when it is longer than `max_run` (it leaves the buffer before it ends),
// when the stream starts inside it, when an outage falls in it
// (drop_open_runs), when its samples are unevenly spaced (an interval over
// twice another: the cubic would extrapolate) or when the cubic goes beyond
// twice the clip (no swing turns that fast; the points are not a peak's).
// The output lags the input by max_run + 4 samples, fixed, so that every
// sample leaves in order. Timestamps must increase (FootNavigator drops
// repeated and backward ones before this stage).
//
// Disabled (clip_radps = 0), push() returns the input at once: no delay.
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/nav/imu_sample.h"

namespace magstride {

template <typename T>
struct GyroClipConfig {
  // |rate| at or above which a reading counts as clipped, rad/s; 0: off.
  // Set it just under the sensor's range as the recordings show it.
  T clip_radps = T(0);
  int max_run = 16;  // samples, 1..kMaxRun
};

struct GyroClipCounters {
  uint32_t runs_repaired = 0;   // per axis and run
  uint32_t runs_passed = 0;     // passed on as read (see above why)
  uint32_t samples_raised = 0;  // axis samples the cubic raised
};

template <typename T>
class GyroClipRepair {
 public:
  static constexpr int kMaxRun = 32;
  static constexpr int kSide = 2;  // samples each side of a run for the cubic
  static constexpr int kCapacity = kMaxRun + 2 * kSide + 1;  // the longest delay plus the newest

  explicit GyroClipRepair(const GyroClipConfig<T>& config);

  bool enabled() const { return config_.clip_radps > T(0); }
  // Samples between a sample's push and its release.
  int delay() const { return delay_; }
  // Takes the newest sample; returns true and sets `out` to the sample
  // delay() pushes back once that many have come in.
  bool push(const ImuSample<T>& sample, ImuSample<T>& out);
  const GyroClipCounters& counters() const { return counters_; }
  // An outage: the runs open now are passed on as read (the samples after it
  // are no continuation of the peak).
  void drop_open_runs();
  void reset();

 private:
  // i-th newest sample (0: the one just pushed).
  ImuSample<T>& back(int i) { return buf_[(head_ - 1 - i + 2 * kCapacity) % kCapacity]; }
  // Replaces the run ending kSide samples back; false (nothing changed)
  // where the spacing or the cubic rules it out.
  bool repair(int axis, int run);

  GyroClipConfig<T> config_;
  int delay_ = 0;
  ImuSample<T> buf_[kCapacity];
  int head_ = 0;    // slot for the next sample
  int count_ = 0;   // samples held, <= delay_ + 1
  int run_[3] = {0, 0, 0};    // samples of the open run, per axis
  int after_[3] = {0, 0, 0};  // unclipped samples since that run ended
  bool passed_[3] = {false, false, false};  // the open run is already counted as passed
  GyroClipCounters counters_;
};

extern template class GyroClipRepair<float>;
extern template class GyroClipRepair<double>;

}  // namespace magstride
