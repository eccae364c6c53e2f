#include "common/pipeline/sample_screen.h"

#include <cmath>

namespace magstride {

const char* verdict_name(SampleVerdict v) {
  switch (v) {
    case SampleVerdict::kAccepted: return "accepted";
    case SampleVerdict::kAcceptedAfterGap: return "time_rebase";
    case SampleVerdict::kNonFinite: return "non_finite";
    case SampleVerdict::kBeyondFullScale: return "beyond_full_scale";
    case SampleVerdict::kRepeatedTime: return "repeated_time";
    case SampleVerdict::kTimeBackwards: return "time_backwards";
    case SampleVerdict::kTimeJump: return "time_jump";
  }
  return "?";
}

namespace {
// Non-finite compares false both ways, so "not within" catches NaN too.
template <typename T>
bool within(const Vec3<T>& v, T limit) {
  for (int i = 0; i < 3; ++i)
    if (!(std::fabs(v[i]) <= limit)) return false;
  return true;
}
template <typename T>
bool finite(const Vec3<T>& v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}
// Stamps beyond +-2^62 us (146,000 years) are corrupt, and refusing them
// keeps every later difference of two accepted stamps inside int64_t (the
// navigation subtracts them in many places).
bool corrupt_stamp(int64_t t_us) {
  constexpr int64_t kMaxStamp = int64_t(1) << 62;
  return t_us > kMaxStamp || t_us < -kMaxStamp;
}
// A corrupt stamp near INT64_MIN/MAX must not overflow the difference.
int64_t step(int64_t from, int64_t to) {
  if (from < 0 && to > INT64_MAX + from) return INT64_MAX;
  if (from > 0 && to < INT64_MIN + from) return INT64_MIN;
  return to - from;
}
}  // namespace

template <typename T>
SampleVerdict SampleScreen<T>::classify(const ImuSample<T>& s) const {
  if (!finite(s.accel_b_mps2) || !finite(s.gyro_b_radps)) return SampleVerdict::kNonFinite;
  if (!within(s.accel_b_mps2, config_.accel_full_scale_mps2) || !within(s.gyro_b_radps, config_.gyro_full_scale_radps))
    return SampleVerdict::kBeyondFullScale;
  if (corrupt_stamp(s.time_us)) return SampleVerdict::kTimeJump;
  if (!have_last_) return SampleVerdict::kAccepted;
  const int64_t dt = step(last_us_, s.time_us);
  if (dt > 0 && dt <= config_.max_step_us) return SampleVerdict::kAccepted;
  if (have_dropped_time_) {
    const int64_t from_dropped = step(dropped_time_us_, s.time_us);
    if (from_dropped > 0 && from_dropped <= config_.max_step_us) return SampleVerdict::kAcceptedAfterGap;
  }
  if (dt == 0) return SampleVerdict::kRepeatedTime;
  return dt < 0 ? SampleVerdict::kTimeBackwards : SampleVerdict::kTimeJump;
}

template <typename T>
SampleVerdict SampleScreen<T>::apply(const ImuSample<T>& s) {
  const SampleVerdict v = classify(s);
  switch (v) {
    case SampleVerdict::kAccepted:
    case SampleVerdict::kAcceptedAfterGap:
      if (v == SampleVerdict::kAcceptedAfterGap) ++counters_.time_rebases;
      have_last_ = true;
      last_us_ = s.time_us;
      have_dropped_time_ = false;
      break;
    case SampleVerdict::kNonFinite: ++counters_.non_finite; break;
    case SampleVerdict::kBeyondFullScale: ++counters_.beyond_full_scale; break;
    case SampleVerdict::kRepeatedTime: ++counters_.repeated_time; break;
    case SampleVerdict::kTimeBackwards:
    case SampleVerdict::kTimeJump:
      if (v == SampleVerdict::kTimeJump) {
        ++counters_.time_jumps;
      } else {
        ++counters_.time_backwards;
      }
      // Only a stamp further off than max_step_us can start a new time
      // base: a row or two stamped a few ms early are reordered rows, and
      // the rows after them continue from the last good one.
      if (corrupt_stamp(s.time_us)) break;  // never a new time base
      if (v == SampleVerdict::kTimeJump || step(last_us_, s.time_us) < -config_.max_step_us) {
        have_dropped_time_ = true;
        dropped_time_us_ = s.time_us;
      }
      break;
  }
  return v;
}

template <typename T>
bool SampleScreen<T>::apply_mag(const Vec3<T>& mag_uT) {
  if (within(mag_uT, config_.mag_full_scale_uT)) return true;
  ++counters_.mag_rejected;
  return false;
}

template class SampleScreen<float>;
template class SampleScreen<double>;

}  // namespace magstride
