// Software in the loop through the drivers: each cycle takes the next record
// of a SIL stream (common/protocol/sil_stream.h), loads it into the
// register-level emulators of the three parts, and reads it back through the
// real drivers (SensorIo), so the posix process and the QEMU board's
// Cortex-M7 image run the same driver code as the boot's image, which links
// neither this nor the emulators (magstride_sil in firmware/CMakeLists.txt). Faults are injected on the
// emulators (emul()); a record's missing IMU sample (flags bit 1/2) takes
// that boot's link down on its emulator for the record.
#pragma once

#include <cstddef>
#include <cstdint>

#include "firmware/app/sensor_io.h"
#include "firmware/drivers/emul/adis16470_emul.h"
#include "firmware/drivers/emul/lis3mdl_emul.h"

namespace magstride {

class ByteReader {
 public:
  virtual size_t read(void* buf, size_t n) = 0;  // bytes read; 0 at the end

 protected:
  ~ByteReader() = default;
};

struct SilEmulators {
  emul::Adis16470Emul imu[2];
  emul::Lis3mdlEmul mag;
};

class SilSensorSource : public AppIo {
 public:
  SilSensorSource(ByteReader* reader, uint32_t period_us, FrameSink* sink);
  // Driver initialisation (identity checks, configuration): fault flags.
  uint16_t init();
  bool read_sample(PipelineInput<float>& in, uint16_t* faults) override;
  void send_frame(const CanFrame& f, int64_t time_us) override { io_.send_frame(f, time_us); }

  SilEmulators& emul() { return emul_; }
  bool stream_error() const { return stream_error_; }
  // Called with the record index before each record reaches the emulators.
  void set_hook(void (*hook)(uint32_t index, SilEmulators& e, void* ctx), void* ctx) {
    hook_ = hook;
    hook_ctx_ = ctx;
  }

 private:
  ByteReader* reader_;
  SilEmulators emul_;
  Adis16470 left_, right_;
  Lis3mdl mag_;
  SensorIo io_;
  uint32_t index_ = 0;
  bool stream_error_ = false;
  bool stream_link_down_[kFootCount] = {false, false};  // the last record's flags bits 1-2
  void (*hook_)(uint32_t, SilEmulators&, void*) = nullptr;
  void* hook_ctx_ = nullptr;
};

}  // namespace magstride
