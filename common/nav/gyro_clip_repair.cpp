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
    passed_[a] = false;
  }
}

template <typename T>
void GyroClipRepair<T>::drop_open_runs() {
  for (int a = 0; a < 3; ++a) {
    if (run_[a] > 0 && !passed_[a]) {
      passed_[a] = true;
      ++counters_.runs_passed;
    }
  }
}

template <typename T>
bool GyroClipRepair<T>::repair(int axis, int run) {
  // The run is back(kSide) .. back(kSide + run - 1); the cubic's points are
  // back(0), back(1) after it and back(kSide + run), back(kSide + run + 1)
  // before it.
  const int oldest = kSide + run + 1;
  int64_t dt_min = INT64_MAX, dt_max = 0;
  for (int i = 0; i < oldest; ++i) {
    const int64_t dt = back(i).time_us - back(i + 1).time_us;
    if (dt < dt_min) dt_min = dt;
    if (dt > dt_max) dt_max = dt;
  }
  if (dt_min <= 0 || dt_max > 2 * dt_min) return false;
  // Times relative to the oldest point, in seconds.
  const int idx[4] = {oldest, kSide + run, 1, 0};
  const int64_t t0_us = back(oldest).time_us;
  T t[4], y[4];
  for (int i = 0; i < 4; ++i) {
    t[i] = T(back(idx[i]).time_us - t0_us) * T(1e-6);
    y[i] = back(idx[i]).gyro_b_radps(axis);
  }
  T p[kMaxRun];
  const T limit = T(2) * config_.clip_radps;
  for (int j = 0; j < run; ++j) {
    const T tj = T(back(kSide + j).time_us - t0_us) * T(1e-6);
    T v = T(0);
    for (int i = 0; i < 4; ++i) {
      T l = T(1);
      for (int k = 0; k < 4; ++k)
        if (k != i) l *= (tj - t[k]) / (t[i] - t[k]);
      v += y[i] * l;
    }
    if (!(v <= limit && v >= -limit)) return false;  // NaN-safe
    p[j] = v;
  }
  for (int j = 0; j < run; ++j) {
    T& g = back(kSide + j).gyro_b_radps(axis);
    // The true rate is at least the reading: only raise it, never flip it.
    if ((g > T(0) && p[j] > g) || (g < T(0) && p[j] < g)) {
      g = p[j];
      ++counters_.samples_raised;
    }
  }
  return true;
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
      run_[a] += (run_[a] > 0 ? after_[a] : 0) + 1;
      if (run_[a] > config_.max_run + 1) run_[a] = config_.max_run + 1;  // held there beyond
      after_[a] = 0;
      // Its first sample is about to leave the buffer unrepaired.
      if (!passed_[a] && run_[a] > config_.max_run) {
        passed_[a] = true;
        ++counters_.runs_passed;
      }
      continue;
    }
    if (run_[a] == 0) continue;
    if (++after_[a] < kSide) continue;
    if (!passed_[a]) {
      // Fewer samples held than the run and its points: the stream began
      // inside the run or just before it.
      if (run_[a] + 2 * kSide <= count_ && repair(a, run_[a])) {
        ++counters_.runs_repaired;
      } else {
        ++counters_.runs_passed;
      }
    }
    run_[a] = 0;
    after_[a] = 0;
    passed_[a] = false;
  }
  if (count_ <= delay_) return false;
  out = back(delay_);
  return true;
}

template class GyroClipRepair<float>;
template class GyroClipRepair<double>;

}  // namespace magstride
