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

namespace {

bool finite6(const ImuSample<float>& s) { return s.accel_b_mps2.allFinite() && s.gyro_b_radps.allFinite(); }

}  // namespace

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
  // A record without a foot's sample is that boot's link down, on the
  // emulator, so the drivers meet it as the boot does (failed reads, the
  // sample held, then lost: SensorIo). Only on a change, and before the
  // hook, so that a test's own link fault still holds.
  for (int f = 0; f < kFootCount; ++f) {
    const bool down = !s.imu_valid[f];
    if (down != stream_link_down_[f]) emul_.imu[f].set_link(!down);
    stream_link_down_[f] = down;
  }
  if (hook_) hook_(index_, emul_, hook_ctx_);
  ++index_;
  // The parts cannot say NaN or infinity; a stream that does (a test's
  // injection) has it passed around the emulators, which would turn it into
  // a register word, to the pipeline's sample screen: one rule for every
  // input, whatever brought it.
  bool raw_imu[kFootCount] = {false, false};
  float a[3], g[3];
  for (int f = 0; f < kFootCount; ++f) {
    raw_imu[f] = s.imu_valid[f] && !finite6(s.imu[f]);
    if (raw_imu[f]) continue;  // no new sample on the part: the held one is replaced below
    for (int i = 0; i < 3; ++i) {
      a[i] = s.imu[f].accel_b_mps2(i);
      g[i] = s.imu[f].gyro_b_radps(i);
    }
    emul_.imu[f].set_sample(a, g);
  }
  const bool raw_mag = s.mag_valid && !s.mag_uT.allFinite();
  if (s.mag_valid && !raw_mag) {
    const float b[3] = {s.mag_uT.x(), s.mag_uT.y(), s.mag_uT.z()};
    emul_.mag.set_field(b);
  }
  const bool ok = io_.read_sample(in, faults);
  for (int f = 0; f < kFootCount; ++f) {
    if (!raw_imu[f]) continue;
    in.imu[f].accel_b_mps2 = s.imu[f].accel_b_mps2;
    in.imu[f].gyro_b_radps = s.imu[f].gyro_b_radps;
  }
  if (raw_mag) {
    in.mag_uT = s.mag_uT;
    in.mag_valid = true;
  }
  // The data-ready instant: on the boot a timer captures the magnetometer's
  // DRDY edge; here the stream carries it (the emulator has no clock).
  if (in.mag_valid) in.mag_age_us = s.mag_age_us;
  return ok;
}

}  // namespace magstride
