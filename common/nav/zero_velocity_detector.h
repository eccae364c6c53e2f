// Zero-velocity (stance) detectors over a trailing window of W samples.
//
//   SHOE (GLRT, Skog et al. 2010):
//     T = 1/W sum_k ( |a_k - g a_mean/|a_mean||^2 / sigma_a^2 + |w_k|^2 / sigma_g^2 )
//   ARED (angular rate energy): T = 1/W sum_k |w_k|^2            [rad^2/s^2]
//   AMVD (acceleration moving variance): T = 1/W sum_k |a_k - a_mean|^2 [m^2/s^4]
// The foot is still when T < threshold. The window ends at the newest sample;
// FootNavigator applies the decision to the window's centre (delaying its
// output by (W-1)/2 samples), or to the newest sample with a trailing window.
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/nav/imu_sample.h"

namespace magstride {

enum class DetectorKind : uint8_t { kShoe = 0, kAred = 1, kAmvd = 2 };

template <typename T>
struct DetectorConfig {
  DetectorKind kind = DetectorKind::kShoe;
  int window = 5;               // samples, 1..kMaxWindow
  T gravity_mps2 = T(9.80665);
  // SHOE weights as PyShoe's (0.01 m/s^2, 0.01 deg/s): the rate term
  // dominates, so heel-strike ringing in the accelerometer does not hide a
  // stance. OpenShoe's 0.1 deg/s weighs the accelerometer 100x more and lost
  // most stances of fast gait on the PyShoe recordings.
  T sigma_accel_mps2 = T(0.01);
  T sigma_gyro_radps = T(0.01 * 3.14159265358979 / 180.0);
  // Still when the statistic is below this: 1e7 here means a rate of about
  // 0.55 rad/s with a still accelerometer (docs/navigation.md for the choice).
  T threshold = T(1e7);
};

template <typename T>
class ZeroVelocityDetector {
 public:
  static constexpr int kMaxWindow = 32;

  explicit ZeroVelocityDetector(const DetectorConfig<T>& config);

  // Adds a sample; returns true when the window is full and the foot is still.
  bool push(const ImuSample<T>& sample);
  // The statistic after the last push (infinity until the window is full).
  T statistic() const { return statistic_; }
  const DetectorConfig<T>& config() const { return config_; }
  void reset();

 private:
  T compute() const;

  DetectorConfig<T> config_;
  Vec3<T> accel_[kMaxWindow];
  Vec3<T> gyro_[kMaxWindow];
  int head_ = 0;
  int count_ = 0;
  T statistic_;
};

extern template class ZeroVelocityDetector<float>;
extern template class ZeroVelocityDetector<double>;

}  // namespace magstride
