#include "common/nav/zero_velocity_detector.h"

#include <cmath>
#include <limits>

#include "common/eigen.h"

namespace magstride {

template <typename T>
ZeroVelocityDetector<T>::ZeroVelocityDetector(const DetectorConfig<T>& config)
    : config_(config) {
  if (config_.window < 1) config_.window = 1;
  if (config_.window > kMaxWindow) config_.window = kMaxWindow;
  if (config_.adapt_blocks < 1) config_.adapt_blocks = 1;
  if (config_.adapt_blocks > kAdaptBlocks) config_.adapt_blocks = kAdaptBlocks;
  if (!config_.adaptive) config_.fast_window = 0;  // it would only add delay
  if (config_.fast_window != 0 && config_.fast_window < config_.window) config_.fast_window = config_.window;
  if (config_.fast_window > kMaxWindow) config_.fast_window = kMaxWindow;
  span_ = config_.fast_window > config_.window ? config_.fast_window : config_.window;
  // exp(-block / memory) = 2^(-block / memory / ln2), once.
  if (config_.split && config_.split_memory_us > 0)
    split_decay_ = exp2_det(-T(config_.adapt_block_us) / T(config_.split_memory_us) * T(1.44269504088896341));
  reset();
}

template <typename T>
void ZeroVelocityDetector<T>::reset() {
  head_ = 0;
  count_ = 0;
  statistic_ = std::numeric_limits<T>::infinity();
  threshold_ = config_.threshold;
  block_open_ = false;
  block_start_us_ = 0;
  block_min_ = std::numeric_limits<T>::infinity();
  blocks_ = 0;
  block_head_ = 0;
  for (T& h : split_hist_) h = T(0);
  split_valid_ = false;
  split_threshold_ = config_.threshold;
  split_raise_cap_ = std::numeric_limits<T>::infinity();
  split_read_us_ = INT64_MIN / 2;  // the first sample reads (an empty histogram: no split)
  gait_raised_ = false;
}

template <typename T>
void ZeroVelocityDetector<T>::adapt_split(T fast_stat, T still_stat, int64_t time_us) {
  adapt(fast_stat, time_us);
  split_add(still_stat);
  if (time_us - split_read_us_ >= config_.adapt_block_us) {
    split_read_us_ = time_us;
    split_close();
  }
  if (!split_valid_) {
    if (!gait_raised_) threshold_ = config_.threshold;
    return;
  }
  // A raise the cap takes back to the base threshold or below is no raise:
  // the split's threshold stands.
  if (!gait_raised_ || !(split_raise_cap_ > config_.threshold)) {
    threshold_ = split_threshold_;
  } else if (threshold_ > split_raise_cap_) {
    threshold_ = split_raise_cap_;
  }
}

template <typename T>
void ZeroVelocityDetector<T>::split_add(T statistic) {
  if (!(statistic > T(0)) || !(statistic < std::numeric_limits<T>::infinity())) return;  // NaN-safe
  const T log10_stat = log2_det(statistic) * T(0.30102999566398120);  // log10 2
  T at = (log10_stat - T(kSplitLowDecade)) * T(kSplitBinsPerDecade);
  if (at < T(0)) at = T(0);
  if (at > T(kSplitBins - 1)) at = T(kSplitBins - 1);
  split_hist_[int(at)] += T(1);
}

template <typename T>
void ZeroVelocityDetector<T>::split_close() {
  // Otsu over the bins: the cut maximising w0 w1 (m0 - m1)^2, bin units.
  T total = T(0), moment = T(0);
  for (int i = 0; i < kSplitBins; ++i) {
    total += split_hist_[i];
    moment += split_hist_[i] * T(i);
  }
  const T least = config_.split_min_fraction * total;
  T w0 = T(0), s0 = T(0), best = T(-1), still_mean = T(0), moving_mean = T(0);
  for (int k = 0; k + 1 < kSplitBins; ++k) {
    w0 += split_hist_[k];
    s0 += split_hist_[k] * T(k);
    const T w1 = total - w0;
    if (w0 < least || w1 < least || !(w0 > T(0)) || !(w1 > T(0))) continue;
    const T m0 = s0 / w0, m1 = (moment - s0) / w1;
    const T v = w0 * w1 * (m1 - m0) * (m1 - m0);
    if (v > best) {
      best = v;
      still_mean = m0;
      moving_mean = m1;
    }
  }
  for (T& h : split_hist_) h *= split_decay_;
  const T bins = T(kSplitBinsPerDecade);
  split_valid_ = best >= T(0) && moving_mean - still_mean >= config_.split_min_separation_decades * bins;
  if (!split_valid_) return;
  // Bin k holds log10 T in [k, k+1) / bins + kSplitLowDecade: its centre.
  const T moving_decade = T(kSplitLowDecade) + (moving_mean + T(0.5)) / bins;
  const T log2_10 = T(3.32192809488736235);
  split_raise_cap_ = exp2_det((moving_decade - config_.split_raise_cap_decades) * log2_10);
  T th = exp2_det((moving_decade - config_.split_offset_decades) * log2_10);
  if (th > config_.threshold) th = config_.threshold;
  // A moving mode too still for a threshold at or above split_min is a
  // standing foot's own spread (its statistic spans 1e3-1e5), not a motion:
  // no split, or the first strides after a stand would be judged at
  // split_min (2017-11-27-11-18-11 lost its first two stances to it).
  if (th < config_.split_min_threshold) {
    split_valid_ = false;
    return;
  }
  split_threshold_ = th;
}

template <typename T>
void ZeroVelocityDetector<T>::adapt(T statistic, int64_t time_us) {
  if (!block_open_) {
    block_open_ = true;
    block_start_us_ = time_us;
    block_min_ = statistic;
    return;
  }
  if (time_us - block_start_us_ < config_.adapt_block_us) {
    if (statistic < block_min_) block_min_ = statistic;
    return;
  }
  const T closed = block_min_;
  block_start_us_ = time_us;
  block_min_ = statistic;
  gait_raised_ = false;
  if (!(config_.adapt_margin * closed > config_.threshold)) {  // NaN-safe
    threshold_ = config_.threshold;
    return;
  }
  block_minima_[block_head_] = closed;
  block_head_ = (block_head_ + 1) % config_.adapt_blocks;
  if (blocks_ < config_.adapt_blocks) ++blocks_;
  // Median of the fast blocks' minima (insertion sort of <= 9 values).
  T v[kAdaptBlocks];
  for (int i = 0; i < blocks_; ++i) {
    const T x = block_minima_[i];
    int j = i;
    for (; j > 0 && v[j - 1] > x; --j) v[j] = v[j - 1];
    v[j] = x;
  }
  const T floor = blocks_ % 2 ? v[blocks_ / 2] : T(0.5) * (v[blocks_ / 2 - 1] + v[blocks_ / 2]);
  T th = config_.adapt_margin * floor;
  if (!(th > config_.threshold)) th = config_.threshold;
  if (th > config_.adapt_max_threshold) th = config_.adapt_max_threshold;
  threshold_ = th;
  gait_raised_ = th > config_.threshold;
}

template <typename T>
bool ZeroVelocityDetector<T>::push(const ImuSample<T>& sample) {
  accel_[head_] = sample.accel_b_mps2;
  gyro_[head_] = sample.gyro_b_radps;
  head_ = (head_ + 1) % kMaxWindow;
  if (count_ < span_) ++count_;
  if (count_ < span_) {
    statistic_ = std::numeric_limits<T>::infinity();
    return false;
  }
  // Centred: the short window sits centred in the span; trailing: both end
  // at the newest sample.
  const T still_stat = compute(config_.window, config_.centred ? (span_ - 1) / 2 - (config_.window - 1) / 2 : 0);
  // Without a fast window the short statistic serves both.
  const T fast_stat = config_.fast_window ? compute(config_.fast_window, 0) : still_stat;  // the span itself
  if (config_.adaptive && config_.split) {
    adapt_split(fast_stat, still_stat, sample.time_us);
  } else if (config_.adaptive) {
    adapt(fast_stat, sample.time_us);
  }
  statistic_ = threshold_ > config_.threshold ? fast_stat : still_stat;
  return statistic_ < threshold_;
}

template <typename T>
T ZeroVelocityDetector<T>::compute(int n, int back) const {
  // Ring index of the window's k-th sample (oldest first); head_ is the
  // slot after the newest, and back + n <= span_ <= kMaxWindow.
  const int first = head_ - back - n + kMaxWindow;
  auto at = [first](int k) { return (first + k) % kMaxWindow; };
  const T inv_n = T(1) / T(n);
  Vec3<T> a_mean = Vec3<T>::Zero();
  for (int k = 0; k < n; ++k) a_mean += accel_[at(k)];
  a_mean *= inv_n;

  T sum = T(0);
  switch (config_.kind) {
    case DetectorKind::kShoe: {
      const T norm = a_mean.norm();
      const Vec3<T> g_dir = norm > T(0) ? Vec3<T>(a_mean / norm) : Vec3<T>::Zero();
      const T wa = T(1) / (config_.sigma_accel_mps2 * config_.sigma_accel_mps2);
      const T wg = T(1) / (config_.sigma_gyro_radps * config_.sigma_gyro_radps);
      for (int k = 0; k < n; ++k) {
        sum += wa * (accel_[at(k)] - config_.gravity_mps2 * g_dir).squaredNorm() +
               wg * gyro_[at(k)].squaredNorm();
      }
      break;
    }
    case DetectorKind::kAred:
      for (int k = 0; k < n; ++k) sum += gyro_[at(k)].squaredNorm();
      break;
    case DetectorKind::kAmvd:
      for (int k = 0; k < n; ++k) sum += (accel_[at(k)] - a_mean).squaredNorm();
      break;
  }
  return sum * inv_n;
}

template class ZeroVelocityDetector<float>;
template class ZeroVelocityDetector<double>;

}  // namespace magstride
