// libFuzzer target: the SIL stream decoder (common/protocol/sil_stream). The
// input is a stream as magstride-sil-pack writes it: the 96-byte header, then
// 72-byte records (a short tail is ignored, as the SIL source refuses it).
//   - The header decodes or not; one that decodes encodes back to the same
//     bytes (all but the two padding bytes), and its pipeline configuration
//     builds and runs a NavPipeline<float> over the records: a decoded value
//     that gets past the sample screen and breaks the navigation (a sanitizer
//     report, a non-finite state in a valid output) is a finding.
//   - A record is refused exactly when its structure is not the layout's
//     (flags bits 3-7 or byte 71 set), and then leaves the input untouched;
//     one that decodes, with whatever values (the screen is the pipeline's),
//     encodes back to its bytes (the magnetometer's only when its sample is
//     valid: the encoder zeroes the rest, as the format says), and its flags
//     bits 1-2 are the feet's imu_valid.
// Built and run by scripts/run-fuzz.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <new>

#include "common/pipeline/nav_pipeline.h"
#include "common/pipeline/pipeline_defaults.h"
#include "common/protocol/sil_stream.h"

using magstride::NavPipeline;
using magstride::PipelineConfig;
using magstride::PipelineInput;
using magstride::PipelineOutput;
using magstride::SilHeader;

namespace {

bool state_finite(const magstride::NavState<float>& s) {
  return s.pos_n_m.allFinite() && s.vel_n_mps.allFinite() && s.q_nav_from_body.coeffs().allFinite() &&
         s.accel_bias_b_mps2.allFinite() && s.gyro_bias_b_radps.allFinite();
}

// The pipeline lives in static storage, as on the MCU (it is large for a
// stack), rebuilt for each input.
alignas(NavPipeline<float>) unsigned char g_pipeline_storage[sizeof(NavPipeline<float>)];

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  SilHeader h;
  const bool header_ok = magstride::decode_sil_header(data, size, h);
  if (header_ok) {
    uint8_t again[SilHeader::kBytes];
    magstride::encode_sil_header(h, again);
    if (std::memcmp(again, data, 94) != 0 || again[94] != 0 || again[95] != 0) __builtin_trap();
  }
  NavPipeline<float>* pipeline = nullptr;
  if (header_ok) pipeline = new (g_pipeline_storage) NavPipeline<float>(magstride::sil_pipeline_config(h));

  for (size_t at = SilHeader::kBytes; size >= SilHeader::kBytes && at + SilHeader::kRecordBytes <= size;
       at += SilHeader::kRecordBytes) {
    const uint8_t* p = data + at;
    PipelineInput<float> in;
    in.time_us = 0x5A5A5A5A5A5A5A5A;  // what a refusal must leave
    const bool structured = (p[68] & ~7u) == 0 && p[71] == 0;
    if (magstride::decode_sil_record(p, in) != structured) __builtin_trap();
    if (!structured) {
      if (in.time_us != 0x5A5A5A5A5A5A5A5A) __builtin_trap();
      continue;
    }
    if (in.imu_valid[magstride::kLeftFoot] != ((p[68] & 2u) == 0) ||
        in.imu_valid[magstride::kRightFoot] != ((p[68] & 4u) == 0))
      __builtin_trap();
    uint8_t again[SilHeader::kRecordBytes];
    magstride::encode_sil_record(in, again);
    if (std::memcmp(again, p, 56) != 0 || again[68] != p[68] || again[71] != 0) __builtin_trap();
    if (in.mag_valid && (std::memcmp(again + 56, p + 56, 12) != 0 || std::memcmp(again + 69, p + 69, 2) != 0))
      __builtin_trap();
    if (!in.mag_valid && (in.mag_age_us != 0 || again[69] != 0 || again[70] != 0)) __builtin_trap();
    if (pipeline == nullptr) continue;
    const PipelineOutput<float> out = pipeline->step(in);
    for (int f = 0; f < magstride::kFootCount; ++f)
      if (out.foot[f].valid && !state_finite(out.foot[f].state)) __builtin_trap();
  }
  if (pipeline != nullptr) pipeline->~NavPipeline<float>();
  return 0;
}
