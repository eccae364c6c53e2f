#include "firmware/app/sil_source.h"

#include "common/protocol/sil_stream.h"

namespace magstride {

SilSensorSource::SilSensorSource(ByteReader* reader, uint32_t period_us, FrameSink* sink)
    : reader_(reader), left_(emul_.imu[kLeftFoot]), right_(emul_.imu[kRightFoot]), mag_(emul_.mag),
      io_(left_, right_, mag_, period_us, sink) {}

uint16_t SilSensorSource::init() {
  // The parts have produced a first sample by the time the MCU talks to them.
  const float zero[3] = {0, 0, 0};
  emul_.imu[0].set_sample(zero, zero);
  emul_.imu[1].set_sample(zero, zero);
  return io_.init(4);  // DEC_RATE 4: 2000 Hz / 5 = 400 Hz
}

bool SilSensorSource::read_sample(PipelineInput<float>& in, uint16_t* faults) {
  uint8_t rec[SilHeader::kRecordBytes];
  const size_t n = reader_->read(rec, sizeof rec);
  PipelineInput<float> s;
  if (n == 0) return false;
  if (n != sizeof rec || !decode_sil_record(rec, s)) {
    stream_error_ = true;
    *faults = static_cast<uint16_t>(*faults | kFaultInput);
    return false;
  }
  if (hook_) hook_(index_, emul_, hook_ctx_);
  ++index_;
  float a[3], g[3];
  for (int f = 0; f < kFootCount; ++f) {
    for (int i = 0; i < 3; ++i) {
      a[i] = s.imu[f].accel_b_mps2(i);
      g[i] = s.imu[f].gyro_b_radps(i);
    }
    emul_.imu[f].set_sample(a, g);
  }
  if (s.mag_valid) {
    const float b[3] = {s.mag_uT.x(), s.mag_uT.y(), s.mag_uT.z()};
    emul_.mag.set_field(b);
  }
  const bool ok = io_.read_sample(in, faults);
  // The data-ready instant: on the boot a timer captures the magnetometer's
  // DRDY edge; here the stream carries it (the emulator has no clock).
  if (in.mag_valid) in.mag_age_us = s.mag_age_us;
  return ok;
}

}  // namespace magstride
