#include "firmware/app/sensor_io.h"

namespace magstride {

void SensorIo::configure_screen(PipelineConfig<float>& cfg) {
  // 0.1 % above the largest word's value: the same float product the driver
  // forms must pass.
  constexpr float kWordMax = 32767.f * 1.001f;
  constexpr float kDegToRad = 3.14159265358979f / 180.f;
  for (auto& s : cfg.screen) {
    s.gyro_full_scale_radps = kWordMax * Adis16470::kGyroLsbDps * kDegToRad;
    s.accel_full_scale_mps2 = kWordMax * Adis16470::kAccelLsbG * 9.80665f;
    s.mag_full_scale_uT = kWordMax * Lis3mdl::kUtPerLsb;
  }
}

uint16_t SensorIo::init(uint16_t adis_dec_rate) {
  uint16_t faults = 0;
  if (imu_[kLeftFoot]->init(adis_dec_rate) != SensorStatus::kOk) faults |= kFaultImuLeft;
  if (imu_[kRightFoot]->init(adis_dec_rate) != SensorStatus::kOk) faults |= kFaultImuRight;
  if (mag_.init() != SensorStatus::kOk) faults |= kFaultMag;
  return faults;
}

bool SensorIo::read_sample(PipelineInput<float>& in, uint16_t* faults) {
  in = PipelineInput<float>();
  in.time_us = cycle_ * static_cast<int64_t>(period_us_);
  ++cycle_;
  for (int f = 0; f < kFootCount; ++f) {
    ImuReading r;
    const SensorStatus s = imu_[f]->read(r);
    const uint16_t flag = f == kLeftFoot ? kFaultImuLeft : kFaultImuRight;
    if (s == SensorStatus::kOk) {
      stale_run_[f] = 0;
      fail_run_[f] = 0;
      last_[f].accel_b_mps2 = Vec3<float>(r.accel_mps2[0], r.accel_mps2[1], r.accel_mps2[2]);
      last_[f].gyro_b_radps = Vec3<float>(r.gyro_radps[0], r.gyro_radps[1], r.gyro_radps[2]);
      have_last_[f] = true;
    } else {
      if (s == SensorStatus::kStale) {
        if (++stale_run_[f] >= kStuckCycles) *faults = static_cast<uint16_t>(*faults | kFaultStuckSensor);
      } else {
        *faults = static_cast<uint16_t>(*faults | flag);
      }
      ++fail_run_[f];
    }
    in.imu_valid[f] = have_last_[f] && fail_run_[f] < kLostCycles;
    in.imu[f] = last_[f];  // the fresh sample, or the last good one held
    in.imu[f].time_us = in.time_us;
  }
  float b[3];
  bool saturated = false;
  const SensorStatus ms = mag_.read(b, &saturated);
  if (ms == SensorStatus::kOk) {
    if (saturated) {
      *faults = static_cast<uint16_t>(*faults | kFaultMagSaturated);
    } else {
      in.mag_uT = Vec3<float>(b[0], b[1], b[2]);
      in.mag_valid = true;
    }
  } else if (ms != SensorStatus::kNoData) {
    *faults = static_cast<uint16_t>(*faults | kFaultMag);
  }
  return true;
}

}  // namespace magstride
