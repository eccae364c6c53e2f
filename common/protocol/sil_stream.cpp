#include "common/protocol/sil_stream.h"

#include <cmath>
#include <cstring>

#include "common/protocol/little_endian.h"

namespace magstride {

namespace {

using le::get_f32;
using le::get_u16;
using le::get_u32;
using le::put_f32;
using le::put_u16;
using le::put_u32;

bool finite3(const float* v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

}  // namespace

bool decode_sil_header(const uint8_t* p, size_t n, SilHeader& h) {
  if (p == nullptr || n < SilHeader::kBytes) return false;
  if (std::memcmp(p, "MSSS", 4) != 0 || get_u16(p + 4) != 3 || get_u16(p + 6) != SilHeader::kBytes) return false;
  SilHeader t;
  t.rate_hz = get_f32(p + 8);
  t.latitude_rad = get_f32(p + 12);
  t.mode = p[16];
  t.feet_present = p[17];
  t.fit_delay_samples = get_u16(p + 18);
  for (int i = 0; i < 3; ++i) {
    t.magnet_pos_left_body_m[i] = get_f32(p + 20 + 4 * i);
    t.magnet_axis_left_body[i] = get_f32(p + 32 + 4 * i);
    t.magnetometer_pos_right_body_m[i] = get_f32(p + 44 + 4 * i);
  }
  t.magnet_moment_Am2 = get_f32(p + 56);
  t.records = get_u32(p + 60);
  for (int i = 0; i < 3; ++i) t.forefoot_lever_b_m[i] = get_f32(p + 64 + 4 * i);
  t.gyro_clip_radps = get_f32(p + 76);
  for (int i = 0; i < 3; ++i) t.accel_clip_mps2[i] = get_f32(p + 80 + 4 * i);
  t.clip_max_run = get_u16(p + 92);
  if (!(t.gyro_clip_radps >= 0.f) || !(t.accel_clip_mps2[0] >= 0.f) || !(t.accel_clip_mps2[1] >= 0.f) ||
      !(t.accel_clip_mps2[2] >= 0.f) || !std::isfinite(t.gyro_clip_radps) || !finite3(t.accel_clip_mps2) ||
      t.clip_max_run > ClipRepair<float>::kMaxRun) {
    return false;
  }
  if (!(t.rate_hz > 10.f && t.rate_hz < 10000.f) || !std::isfinite(t.latitude_rad) || t.mode > 3 ||
      (t.feet_present & ~3u) != 0 || t.feet_present == 0 || !finite3(t.magnet_pos_left_body_m) ||
      !finite3(t.magnet_axis_left_body) || !finite3(t.magnetometer_pos_right_body_m) ||
      !std::isfinite(t.magnet_moment_Am2) || !finite3(t.forefoot_lever_b_m)) {
    return false;
  }
  h = t;
  return true;
}

void encode_sil_header(const SilHeader& h, uint8_t out[SilHeader::kBytes]) {
  std::memset(out, 0, SilHeader::kBytes);
  std::memcpy(out, "MSSS", 4);
  put_u16(out + 4, 3);
  put_u16(out + 6, SilHeader::kBytes);
  put_f32(out + 8, h.rate_hz);
  put_f32(out + 12, h.latitude_rad);
  out[16] = h.mode;
  out[17] = h.feet_present;
  put_u16(out + 18, h.fit_delay_samples);
  for (int i = 0; i < 3; ++i) {
    put_f32(out + 20 + 4 * i, h.magnet_pos_left_body_m[i]);
    put_f32(out + 32 + 4 * i, h.magnet_axis_left_body[i]);
    put_f32(out + 44 + 4 * i, h.magnetometer_pos_right_body_m[i]);
  }
  put_f32(out + 56, h.magnet_moment_Am2);
  put_u32(out + 60, h.records);
  for (int i = 0; i < 3; ++i) put_f32(out + 64 + 4 * i, h.forefoot_lever_b_m[i]);
  put_f32(out + 76, h.gyro_clip_radps);
  for (int i = 0; i < 3; ++i) put_f32(out + 80 + 4 * i, h.accel_clip_mps2[i]);
  put_u16(out + 92, h.clip_max_run);
}

bool decode_sil_record(const uint8_t* p, PipelineInput<float>& in) {
  if ((p[68] & ~7u) != 0 || p[71] != 0) return false;
  PipelineInput<float> r;
  uint64_t t = 0;
  for (int i = 0; i < 8; ++i) t |= static_cast<uint64_t>(p[i]) << (8 * i);
  r.time_us = static_cast<int64_t>(t);
  float v[15];
  for (int i = 0; i < 15; ++i) v[i] = get_f32(p + 8 + 4 * i);
  for (int f = 0; f < kFootCount; ++f) {
    r.imu[f].time_us = r.time_us;
    r.imu[f].accel_b_mps2 = Vec3<float>(v[6 * f], v[6 * f + 1], v[6 * f + 2]);
    r.imu[f].gyro_b_radps = Vec3<float>(v[6 * f + 3], v[6 * f + 4], v[6 * f + 5]);
  }
  r.mag_uT = Vec3<float>(v[12], v[13], v[14]);
  r.mag_valid = (p[68] & 1u) != 0;
  r.imu_valid[kLeftFoot] = (p[68] & 2u) == 0;
  r.imu_valid[kRightFoot] = (p[68] & 4u) == 0;
  r.mag_age_us = r.mag_valid ? int32_t(uint32_t(p[69]) | (uint32_t(p[70]) << 8)) : 0;
  in = r;
  return true;
}

void encode_sil_record(const PipelineInput<float>& in, uint8_t out[SilHeader::kRecordBytes]) {
  std::memset(out, 0, SilHeader::kRecordBytes);
  const uint64_t t = static_cast<uint64_t>(in.time_us);
  for (int i = 0; i < 8; ++i) out[i] = static_cast<uint8_t>((t >> (8 * i)) & 0xFFu);
  for (int f = 0; f < kFootCount; ++f)
    for (int i = 0; i < 3; ++i) {
      put_f32(out + 8 + 24 * f + 4 * i, in.imu[f].accel_b_mps2(i));
      put_f32(out + 20 + 24 * f + 4 * i, in.imu[f].gyro_b_radps(i));
    }
  for (int i = 0; i < 3; ++i) put_f32(out + 56 + 4 * i, in.mag_valid ? in.mag_uT(i) : 0.f);
  out[68] = static_cast<uint8_t>((in.mag_valid ? 1u : 0u) | (in.imu_valid[kLeftFoot] ? 0u : 2u) |
                                 (in.imu_valid[kRightFoot] ? 0u : 4u));
  const int32_t a = in.mag_valid ? in.mag_age_us : 0;
  const uint16_t age = static_cast<uint16_t>(a < 0 ? 0 : (a > 65535 ? 65535 : a));
  out[69] = static_cast<uint8_t>(age & 0xFFu);
  out[70] = static_cast<uint8_t>(age >> 8);
}

}  // namespace magstride
