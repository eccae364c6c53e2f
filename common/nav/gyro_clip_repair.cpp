#include "common/nav/gyro_clip_repair.h"

namespace magstride {

template <typename T>
GyroClipRepair<T>::GyroClipRepair(const GyroClipConfig<T>& config) : config_(config) {
  if (config_.max_run < 1) config_.max_run = 1;
  if (config_.max_run > kMaxRun) config_.max_run = kMaxRun;
  delay_ = enabled() ? config_.max_run + 2 * kSide : 0;
  reset();
}

template <typename T>
void GyroClipRepair<T>::reset() {
  head_ = 0;
  count_ = 0;
  for (int a = 0; a < 3; ++a) {
    run_[a] = 0;
    after_[a] = 0;
  }
}

template <typename T>
void GyroClipRepair<T>::repair(int axis, int run) {
  // The run is back(kSide) .. back(kSide + run - 1); the cubic's points are
  // back(0), back(1) after it and back(kSide + run), back(kSide + run + 1)
  // before it. Times relative to the oldest point, in seconds.
  const int idx[4] = {kSide + run + 1, kSide + run, 1, 0};
  const int64_t t0_us = back(idx[0]).time_us;
  T t[4], y[4];
  for (int i = 0; i < 4; ++i) {
    t[i] = T(back(idx[i]).time_us - t0_us) * T(1e-6);
    y[i] = back(idx[i]).gyro_b_radps(axis);
  }
  for (int j = kSide; j < kSide + run; ++j) {
    ImuSample<T>& s = back(j);
    const T tj = T(s.time_us - t0_us) * T(1e-6);
    T p = T(0);
    for (int i = 0; i < 4; ++i) {
      T l = T(1);
      for (int k = 0; k < 4; ++k)
        if (k != i) l *= (tj - t[k]) / (t[i] - t[k]);
      p += y[i] * l;
    }
    T& g = s.gyro_b_radps(axis);
    // The true rate is at least the reading: only raise it, never flip it.
    if ((g > T(0) && p > g) || (g < T(0) && p < g)) {
      g = p;
      ++counters_.samples_raised;
    }
  }
  ++counters_.runs_repaired;
}

template <typename T>
bool GyroClipRepair<T>::push(const ImuSample<T>& sample, ImuSample<T>& out) {
  if (!enabled()) {
    out = sample;
    return true;
  }
  buf_[head_] = sample;
  head_ = (head_ + 1) % kCapacity;
  if (count_ <= delay_) ++count_;
  const T clip = config_.clip_radps;
  for (int a = 0; a < 3; ++a) {
    const T g = sample.gyro_b_radps(a);
    const bool clipped = g >= clip || g <= -clip;
    if (clipped) {
      // A clip again within kSide samples of the last one continues its run
      // (the reading between is inside the peak too).
      if (run_[a] > 0 && after_[a] > 0) run_[a] += after_[a];
      after_[a] = 0;
      if (run_[a] <= config_.max_run) {
        ++run_[a];
        // The run's first sample is about to leave the buffer unrepaired, or
        // the stream began inside the run (no samples before it).
        if (run_[a] > config_.max_run || run_[a] + kSide > count_) {
          ++counters_.runs_too_long;
          run_[a] = config_.max_run + 1;
        }
      }
      continue;
    }
    if (run_[a] == 0) continue;
    if (++after_[a] < kSide) continue;
    if (run_[a] <= config_.max_run && run_[a] + 2 * kSide <= count_) repair(a, run_[a]);
    run_[a] = 0;
    after_[a] = 0;
  }
  if (count_ <= delay_) return false;
  out = back(delay_);
  return true;
}

template class GyroClipRepair<float>;
template class GyroClipRepair<double>;

}  // namespace magstride
