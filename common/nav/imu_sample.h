// One IMU sample as the navigation sees it: calibrated SI units in the sensor's
// own body axes, stamped in microseconds (integer time stays exact over hours,
// where float seconds would lose sub-millisecond resolution after ~2 h).
#pragma once

#include <cstdint>

#include "common/eigen.h"

namespace magstride {

template <typename T>
struct ImuSample {
  int64_t time_us = 0;
  Vec3<T> accel_b_mps2 = Vec3<T>::Zero();  // specific force
  Vec3<T> gyro_b_radps = Vec3<T>::Zero();
};

}  // namespace magstride
