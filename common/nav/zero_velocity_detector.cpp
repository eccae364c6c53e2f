#include "common/nav/zero_velocity_detector.h"

#include <limits>

namespace magstride {

template <typename T>
ZeroVelocityDetector<T>::ZeroVelocityDetector(const DetectorConfig<T>& config)
    : config_(config) {
  if (config_.window < 1) config_.window = 1;
  if (config_.window > kMaxWindow) config_.window = kMaxWindow;
  reset();
}

template <typename T>
void ZeroVelocityDetector<T>::reset() {
  head_ = 0;
  count_ = 0;
  statistic_ = std::numeric_limits<T>::infinity();
}

template <typename T>
bool ZeroVelocityDetector<T>::push(const ImuSample<T>& sample) {
  accel_[head_] = sample.accel_b_mps2;
  gyro_[head_] = sample.gyro_b_radps;
  head_ = (head_ + 1) % config_.window;
  if (count_ < config_.window) ++count_;
  if (count_ < config_.window) {
    statistic_ = std::numeric_limits<T>::infinity();
    return false;
  }
  statistic_ = compute();
  return statistic_ < config_.threshold;
}

template <typename T>
T ZeroVelocityDetector<T>::compute() const {
  const int n = config_.window;
  const T inv_n = T(1) / T(n);
  Vec3<T> a_mean = Vec3<T>::Zero();
  for (int k = 0; k < n; ++k) a_mean += accel_[k];
  a_mean *= inv_n;

  T sum = T(0);
  switch (config_.kind) {
    case DetectorKind::kShoe: {
      const T norm = a_mean.norm();
      const Vec3<T> g_dir = norm > T(0) ? Vec3<T>(a_mean / norm) : Vec3<T>::Zero();
      const T wa = T(1) / (config_.sigma_accel_mps2 * config_.sigma_accel_mps2);
      const T wg = T(1) / (config_.sigma_gyro_radps * config_.sigma_gyro_radps);
      for (int k = 0; k < n; ++k) {
        sum += wa * (accel_[k] - config_.gravity_mps2 * g_dir).squaredNorm() +
               wg * gyro_[k].squaredNorm();
      }
      break;
    }
    case DetectorKind::kAred:
      for (int k = 0; k < n; ++k) sum += gyro_[k].squaredNorm();
      break;
    case DetectorKind::kAmvd:
      for (int k = 0; k < n; ++k) sum += (accel_[k] - a_mean).squaredNorm();
      break;
  }
  return sum * inv_n;
}

template class ZeroVelocityDetector<float>;
template class ZeroVelocityDetector<double>;

}  // namespace magstride
