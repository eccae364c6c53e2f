// The app's sensors through the real drivers: both ADIS16470s (the left one
// on the magnet boot, over the wired SPI link: the same driver on a second
// bus, chosen over CAN because it keeps both IMUs on one sample trigger and
// one clock, with no second MCU in the magnet boot) and the LIS3MDL.
//
// Faults, per cycle, ORed into the health frame (sticky):
//   an IMU read fails (bus, checksum, the part's DIAG_STAT)  kFaultImuLeft/Right;
//     the foot gets its last good sample again (hold), so one lost sample
//     costs 2.5 ms of stale data, not a hole in the timeline
//   DATA_CNTR stops for kStuckCycles cycles               kFaultStuckSensor (and hold)
//   kLostCycles failures in a row (the remote boot's link)  the foot's sample is
//     marked invalid until reads succeed again (NavPipeline restarts it then)
//   the magnetometer fails                                kFaultMag, no sample this cycle
//   a magnetometer axis at full scale                     kFaultMagSaturated, the sample
//     is withheld from the fit (the magnet too close: the dipole model is wrong there)
// Timestamps come from the cycle count (the fixed-rate timer), not the parts.
#pragma once

#include <cstdint>

#include "firmware/app/nav_app.h"
#include "firmware/drivers/adis16470.h"
#include "firmware/drivers/lis3mdl.h"

namespace magstride {

class FrameSink {
 public:
  virtual void send(const CanFrame& f, int64_t time_us) = 0;

 protected:
  ~FrameSink() = default;
};

class SensorIo : public AppIo {
 public:
  // The sample screen's full scales from these parts' output words (a
  // reading at the end of the int16 range is a saturated reading, not a bad
  // one: ClipRepair's business): ADIS16470 57.2 rad/s and 401.7 m/s^2,
  // LIS3MDL at +-16 gauss 1915 uT. A port calls it on its configuration.
  static void configure_screen(PipelineConfig<float>& cfg);

  static constexpr int kStuckCycles = 4;
  // Consecutive failed reads after which the IMU counts as lost (measured: a
  // restart across a 20-30 ms outage costs more than holding the sample): the pipeline
  // stops the foot instead of holding a sample that no longer describes it.
  static constexpr int kLostCycles = 40;  // 100 ms: shorter outages are held

  SensorIo(Adis16470& left, Adis16470& right, Lis3mdl& mag, uint32_t period_us, FrameSink* sink)
      : imu_{&left, &right}, mag_(mag), period_us_(period_us), sink_(sink) {}

  // Identity checks and configuration of the three parts; the fault flags of
  // those that failed (0: all well).
  uint16_t init(uint16_t adis_dec_rate);
  bool read_sample(PipelineInput<float>& in, uint16_t* faults) override;
  void send_frame(const CanFrame& f, int64_t time_us) override {
    if (sink_) sink_->send(f, time_us);
  }

 private:
  Adis16470* imu_[2];
  Lis3mdl& mag_;
  uint32_t period_us_;
  FrameSink* sink_;
  int64_t cycle_ = 0;
  bool have_last_[2] = {false, false};
  ImuSample<float> last_[2];
  int stale_run_[2] = {0, 0};
  int fail_run_[2] = {0, 0};
};

}  // namespace magstride
