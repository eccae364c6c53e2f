// The sample screen: one rule for every IMU and magnetometer sample before it
// reaches the navigation, whatever brought it (a recording, the SIL stream,
// the drivers). NavPipeline runs one per foot ahead of its FootNavigator, so
// no caller can skip it.
//
// The rule, per foot:
//   a value not finite                         dropped  (kNonFinite)
//   an axis beyond the full scale              dropped  (kBeyondFullScale)
//   time equal to the last accepted sample's   dropped  (kRepeatedTime)
//   time before it                             dropped  (kTimeBackwards)
//   time more than max_step_us after it,
//   or beyond +-2^62 us                        dropped  (kTimeJump)
//   time up to max_step_us after the last
//   sample dropped for a time more than
//   max_step_us off (not the last accepted)    accepted, and the foot
//                                              restarts across the gap
//                                              (kAcceptedAfterGap)
// A dropped sample is never integrated: the navigator's next step spans it.
// One sample of look-behind tells a glitch from a gap without look-ahead: a
// single row stamped 1e9 s late (or early) is followed by a row that
// continues from the last good time, and is dropped alone; a real outage or a
// clock reset is followed by rows that continue from the dropped one's time,
// and the second of them restarts the foot as the remote-IMU outage does
// (FootNavigator::note_gap). Either way the rest of the input stays usable.
//
// No allocation; a few compares per sample.
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/nav/imu_sample.h"

namespace magstride {

template <typename T>
struct SampleScreenConfig {
  // Full scales, any axis, beyond which a value is no reading of the sensor.
  // The defaults are a foot's plausibility bounds, for a recording whose
  // sensor is not known: 420 m/s^2 (42.8 g: the widest foot IMU we know, the
  // ADIS16470, reads up to 40.96 g) and 70 rad/s (4000 deg/s; a running foot
  // peaks near 15 rad/s). The firmware sets its parts' own ranges
  // (SensorIo::configure_screen).
  T accel_full_scale_mps2 = T(420);
  T gyro_full_scale_radps = T(70);
  // 5 mT: the LIS3MDL reads +-1.6 mT; the widest 3-axis parts about +-3 mT.
  T mag_full_scale_uT = T(5000);
  // The longest step integrated across (a few lost samples). The development
  // recordings' longest is 25 ms (OpenShoe, 6 periods at 250 Hz); 50 ms is
  // twice that, and still a short arc of a swing (0.5 rad at 10 rad/s).
  int64_t max_step_us = 50000;
};

enum class SampleVerdict : uint8_t {
  kAccepted = 0,
  kAcceptedAfterGap,  // accepted; the foot restarts across the gap before it
  kNonFinite,
  kBeyondFullScale,
  kRepeatedTime,
  kTimeBackwards,
  kTimeJump,
};
constexpr int kSampleVerdictCount = 7;
inline bool accepted(SampleVerdict v) { return v == SampleVerdict::kAccepted || v == SampleVerdict::kAcceptedAfterGap; }
// Short name for messages and JSON keys ("non_finite", "time_jump", ...).
const char* verdict_name(SampleVerdict v);

struct SampleScreenCounters {
  uint32_t non_finite = 0, beyond_full_scale = 0, repeated_time = 0, time_backwards = 0, time_jumps = 0;
  uint32_t time_rebases = 0;  // kAcceptedAfterGap: restarts across a gap
  uint32_t mag_rejected = 0;  // magnetometer readings marked valid but not finite or beyond full scale
  uint32_t dropped() const { return non_finite + beyond_full_scale + repeated_time + time_backwards + time_jumps; }
  // Everything the screen did not pass as it came (what --strict refuses).
  uint32_t total() const { return dropped() + time_rebases + mag_rejected; }
};

template <typename T>
class SampleScreen {
 public:
  explicit SampleScreen(const SampleScreenConfig<T>& config = SampleScreenConfig<T>()) : config_(config) {}

  // What apply() would say, without changing anything.
  SampleVerdict classify(const ImuSample<T>& s) const;
  // Classifies, counts and moves the time reference.
  SampleVerdict apply(const ImuSample<T>& s);
  // A magnetometer reading the source called valid: still usable?
  bool apply_mag(const Vec3<T>& mag_uT);
  // The source said the link was lost (PipelineInput::imu_valid false): the
  // next sample starts afresh, whatever its time, and is not counted.
  void note_outage() {
    have_last_ = false;
    have_dropped_time_ = false;
  }

  const SampleScreenCounters& counters() const { return counters_; }
  const SampleScreenConfig<T>& config() const { return config_; }

 private:
  SampleScreenConfig<T> config_;
  SampleScreenCounters counters_;
  bool have_last_ = false, have_dropped_time_ = false;
  int64_t last_us_ = 0, dropped_time_us_ = 0;
};

extern template class SampleScreen<float>;
extern template class SampleScreen<double>;

}  // namespace magstride
