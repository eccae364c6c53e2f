// Repairs an IMU's clipped peaks (gyro rate, specific force) before the
// navigation integrates them.
//
// Why: a foot's swing turns faster, and its heel strike jolts harder, than
// some IMUs' range. The 3DM-GX5-25 of the PyShoe set reads flat at -9.12 ..
// -9.21 rad/s on its gyro's y axis for 8-12 samples (40-60 ms) at the
// swing's peak in 11 of its 23 normal-gait trials (2017-11-22-11-36-45: 20
// runs, 137 samples). Every clipped sample loses the rate above the clip, so
// the foot's pitch after the swing is short by a few hundredths of a radian,
// gravity leaks into the horizontal and the foot arrives with a velocity
// error: 0.48 m/s median at the stance starts of 11-36-45 against 0.06-0.1
// m/s on unclipped trials. In the fast session its accelerometer's +y and -z
// heel-strike peaks pile up at 62.8-63.8 m/s^2 (1-3 samples flat) where its
// x axis reaches 78: the impulse above is lost, and the next stance starts
// with that much more velocity (docs/navigation.md, "Accelerometer
// clipping").
//
// How: each channel (the gyro's three axes at one level; each accelerometer
// axis at its own, 0 for one that does not clip) whose |reading| reaches its
// level starts a run (of that sign: a clip of the other sign ends it, and is
// one of its points after one unclipped sample between, else the run passes
// as read, and so does the new run when the old one's end, its points before
// it, was left clipped); when it has been below for two samples, the run (at
// most `max_run` samples long) is replaced by the cubic through the two
// samples before it and the two after it (Lagrange form: four points, no
// solve), where the cubic is beyond the reading with the reading's sign (the
// true value is at least the clip); elsewhere the reading is kept. A run is
// passed on as read, and counted, when it is longer than `max_run` (it
// leaves the buffer before it ends), when the stream starts inside it, when
// an outage falls in it (drop_open_runs), when its samples are unevenly
// spaced (an interval over twice another: the cubic would extrapolate) or
// when the cubic goes beyond twice the clip (no swing or heel strike of
// these sensors goes that far; the points are not a peak's). The output lags
// the input by max_run + 4 samples, fixed, so that every sample leaves in
// order. Timestamps must increase (FootNavigator drops repeated and backward
// ones before this stage).
//
// Disabled (every level 0), push() returns the input at once: no delay.
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/nav/imu_sample.h"

namespace magstride {

template <typename T>
struct ClipRepairConfig {
  // The levels at or beyond which a reading counts as clipped; 0: off. Set
  // each just under the sensor's range as the recordings show it.
  T gyro_radps = T(0);                          // |rate|, any axis
  Vec3<T> accel_mps2 = Vec3<T>::Zero();         // |specific force|, per axis
  int max_run = 16;  // samples, 1..kMaxRun
};

struct ClipCounters {
  uint32_t runs_repaired = 0;   // per axis and run
  uint32_t runs_passed = 0;     // passed on as read (see above why)
  uint32_t samples_raised = 0;  // axis samples the cubic raised
};

template <typename T>
class ClipRepair {
 public:
  static constexpr int kMaxRun = 32;
  static constexpr int kSide = 2;  // samples each side of a run for the cubic
  static constexpr int kCapacity = kMaxRun + 2 * kSide + 1;  // the longest delay plus the newest
  // Channels 0-2: the gyro's axes; 3-5: the accelerometer's.
  static constexpr int kChannels = 6;

  explicit ClipRepair(const ClipRepairConfig<T>& config);

  bool enabled() const { return enabled_; }
  // Samples between a sample's push and its release.
  int delay() const { return delay_; }
  // Takes the newest sample; returns true and sets `out` to the sample
  // delay() pushes back once that many have come in.
  bool push(const ImuSample<T>& sample, ImuSample<T>& out);
  const ClipCounters& gyro_counters() const { return counters_[0]; }
  const ClipCounters& accel_counters() const { return counters_[1]; }
  // An outage: the runs open now are passed on as read (the samples after it
  // are no continuation of the peak).
  void drop_open_runs();
  void reset();

 private:
  // i-th newest sample (0: the one just pushed).
  ImuSample<T>& back(int i) { return buf_[(head_ - 1 - i + 2 * kCapacity) % kCapacity]; }
  static T& reading(ImuSample<T>& s, int channel) {
    return channel < 3 ? s.gyro_b_radps(channel) : s.accel_b_mps2(channel - 3);
  }
  ClipCounters& counters(int channel) { return counters_[channel / 3]; }
  // Replaces the run ending kSide samples back; false (nothing changed)
  // where the spacing or the cubic rules it out.
  bool repair(int channel, int run);
  // The open run has ended, its two points after it in the buffer when
  // `has_points`: repaired where the rules allow (true), else passed;
  // forgotten.
  bool close_run(int channel, bool has_points);

  ClipRepairConfig<T> config_;
  T level_[kChannels];  // 0: the channel is not repaired
  bool enabled_ = false;
  int delay_ = 0;
  ImuSample<T> buf_[kCapacity];
  int head_ = 0;    // slot for the next sample
  int count_ = 0;   // samples held, <= delay_ + 1
  int run_[kChannels];      // samples of the open run, per channel
  int after_[kChannels];    // unclipped samples since that run ended
  bool passed_[kChannels];  // the open run is already counted as passed
  int sign_[kChannels];     // the open run's sign
  ClipCounters counters_[2];  // gyro, accelerometer
};

extern template class ClipRepair<float>;
extern template class ClipRepair<double>;

}  // namespace magstride
