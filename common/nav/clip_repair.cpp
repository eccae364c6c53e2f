#include "common/nav/clip_repair.h"

namespace magstride {

template <typename T>
ClipRepair<T>::ClipRepair(const ClipRepairConfig<T>& config) : config_(config) {
  if (config_.max_run < 1) config_.max_run = 1;
  if (config_.max_run > kMaxRun) config_.max_run = kMaxRun;
  enabled_ = false;
  for (int c = 0; c < kChannels; ++c) {
    const T level = c < 3 ? config_.gyro_radps : config_.accel_mps2(c - 3);
    level_[c] = level > T(0) ? level : T(0);  // NaN or negative: off
    enabled_ = enabled_ || level_[c] > T(0);
  }
  delay_ = enabled_ ? config_.max_run + 2 * kSide : 0;
  reset();
}

template <typename T>
void ClipRepair<T>::reset() {
  head_ = 0;
  count_ = 0;
  for (int c = 0; c < kChannels; ++c) {
    run_[c] = 0;
    after_[c] = 0;
    passed_[c] = false;
    sign_[c] = 0;
  }
}

template <typename T>
void ClipRepair<T>::drop_open_runs() {
  for (int c = 0; c < kChannels; ++c) {
    if (run_[c] > 0 && !passed_[c]) {
      passed_[c] = true;
      ++counters(c).runs_passed;
    }
  }
}

template <typename T>
bool ClipRepair<T>::repair(int channel, int run) {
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
    y[i] = reading(back(idx[i]), channel);
  }
  T p[kMaxRun];
  const T limit = T(2) * level_[channel];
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
    T& g = reading(back(kSide + j), channel);
    // The true value is at least the reading: only raise it, never flip it.
    if ((g > T(0) && p[j] > g) || (g < T(0) && p[j] < g)) {
      g = p[j];
      ++counters(channel).samples_raised;
    }
  }
  return true;
}

template <typename T>
bool ClipRepair<T>::close_run(int channel, bool has_points) {
  bool repaired = false;
  if (!passed_[channel]) {
    // Fewer samples held than the run and its points: the stream began
    // inside the run or just before it.
    repaired = has_points && run_[channel] + 2 * kSide <= count_ && repair(channel, run_[channel]);
    ++(repaired ? counters(channel).runs_repaired : counters(channel).runs_passed);
  }
  run_[channel] = 0;
  after_[channel] = 0;
  passed_[channel] = false;
  return repaired;
}

template <typename T>
bool ClipRepair<T>::push(const ImuSample<T>& sample, ImuSample<T>& out) {
  if (!enabled_) {
    out = sample;
    return true;
  }
  buf_[head_] = sample;
  head_ = (head_ + 1) % kCapacity;
  if (count_ <= delay_) ++count_;
  for (int c = 0; c < kChannels; ++c) {
    const T clip = level_[c];
    if (!(clip > T(0))) continue;
    const T g = reading(back(0), c);
    const int sign = g >= clip ? 1 : (g <= -clip ? -1 : 0);
    bool before_unrepaired = false;
    if (sign != 0 && run_[c] > 0 && sign != sign_[c]) {
      // A clip of the other sign ends the open run (a heel strike's jolt
      // swings through both within a few samples). After kSide - 1 unclipped
      // samples it is the run's last point; sooner, the run has too few
      // points and passes. The new run's points before it are then the old
      // run's end: its repaired estimate, or readings left clipped, which
      // are no points either.
      before_unrepaired = !close_run(c, after_[c] == kSide - 1);
    }
    if (sign != 0) {
      sign_[c] = sign;
      // A clip of the same sign after at most kSide - 1 unclipped samples
      // continues the run (the readings between are inside the peak too).
      run_[c] += (run_[c] > 0 ? after_[c] : 0) + 1;
      if (run_[c] > config_.max_run + 1) run_[c] = config_.max_run + 1;  // held there beyond
      after_[c] = 0;
      // Longer than max_run (the buffer cannot hold it with its points until
      // it ends), or without its points before it: passed.
      if (!passed_[c] && (run_[c] > config_.max_run || before_unrepaired)) {
        passed_[c] = true;
        ++counters(c).runs_passed;
      }
      continue;
    }
    if (run_[c] == 0) continue;
    if (++after_[c] < kSide) continue;
    close_run(c, true);
  }
  if (count_ <= delay_) return false;
  out = back(delay_);
  return true;
}

template class ClipRepair<float>;
template class ClipRepair<double>;

}  // namespace magstride
