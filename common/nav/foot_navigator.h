// Navigation of one foot: alignment, strapdown, stance detection, ZUPT filter.
//
// Push API (as PX4's EKF2): step() takes one sample and returns the foot's state
// and stance event at that sample. No allocation, bounded work per call.
//
// Alignment: the first still period gives roll and pitch (from the mean
// specific force) and the gyro bias (from the mean rate). It completes when the
// period has lasted align_us, or when the foot starts moving after at least
// align_min_us of stillness (real recordings often start walking within half a
// second; the filter refines tilt and bias at every stance after). Heading
// is not observable, so the frame is chosen such that the sensor's x axis,
// projected on the horizontal plane, points along the navigation frame's +x.
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/nav/error_state_filter.h"
#include "common/nav/stance_segmenter.h"
#include "common/nav/strapdown.h"
#include "common/nav/zero_velocity_detector.h"

namespace magstride {

template <typename T>
struct FootNavConfig {
  StrapdownConfig<T> strapdown;
  DetectorConfig<T> detector;
  StanceSegmenterConfig stance;
  FilterNoise<T> noise;
  int64_t align_us = 1000000;
  int64_t align_min_us = 200000;
  bool zero_rate_update = true;
};

template <typename T>
struct FootOutput {
  int64_t time_us = 0;
  NavState<T> state;
  bool aligned = false;
  bool still = false;      // the detector's raw flag
  bool in_stance = false;  // after the minimum-duration rule
  StanceEvent event = StanceEvent::kNone;
};

struct FootCounters {
  uint32_t samples = 0;
  uint32_t zero_dt = 0;      // repeated timestamps: sample skipped
  uint32_t negative_dt = 0;  // time going backwards: sample skipped
  uint32_t zupts = 0;
};

template <typename T>
class FootNavigator {
 public:
  explicit FootNavigator(const FootNavConfig<T>& config);

  FootOutput<T> step(const ImuSample<T>& sample);

  const NavState<T>& state() const { return state_; }
  NavState<T>& mutable_state() { return state_; }
  const ErrorStateFilter<T>& filter() const { return filter_; }
  ErrorStateFilter<T>& mutable_filter() { return filter_; }
  const FootCounters& counters() const { return counters_; }
  bool aligned() const { return aligned_; }
  const FootNavConfig<T>& config() const { return config_; }

 private:
  void align(const ImuSample<T>& sample);

  FootNavConfig<T> config_;
  Strapdown<T> strapdown_;
  ZeroVelocityDetector<T> detector_;
  StanceSegmenter segmenter_;
  ErrorStateFilter<T> filter_;
  NavState<T> state_;
  ImuSample<T> prev_;
  bool have_prev_ = false;
  bool aligned_ = false;
  // Alignment accumulators (double-free: sums of up to a few thousand samples
  // of O(10) values keep ~1e-6 relative precision in float, enough for tilt).
  Vec3<T> align_accel_sum_ = Vec3<T>::Zero();
  Vec3<T> align_gyro_sum_ = Vec3<T>::Zero();
  int32_t align_count_ = 0;
  int64_t align_start_us_ = 0;
  FootCounters counters_;
};

extern template class FootNavigator<float>;
extern template class FootNavigator<double>;

}  // namespace magstride
