// The software-in-the-loop sample stream: what the posix port and the
// Cortex-M7 image in QEMU read in place of the sensor drivers, so that both
// see bit-identical inputs. Written on the host from a recording
// (magstride-sil-pack); little-endian, decoded byte by byte.
//
// Header (96 bytes):
//   0  4  magic "MSSS"         4  u16 version (3)      6  u16 header bytes (96)
//   8  f32 rate_hz            12  f32 latitude_rad
//   16 u8 correction mode (CorrectionMode)  17 u8 feet present (bit0 left, bit1 right)
//   18 u16 fit delay [samples]
//   20 3 x f32 magnet position in the left IMU body [m]
//   32 3 x f32 magnet axis in the left IMU body (unit)
//   44 3 x f32 magnetometer position in the right IMU body [m]
//   56 f32 magnet moment [A m^2]      60 u32 record count
//   64 3 x f32 forefoot lever in each IMU body [m] (the rocker ZUPT's: the
//      boot's geometry; zero: the plain ZUPT)
//   76 f32 gyro clip level [rad/s] (ClipRepair, as the sensor's .nav sets
//      it; 0: off)          80 3 x f32 accelerometer clip levels per axis
//      [m/s^2] (0: that axis off)
//   92 u16 clip repair's longest run [samples] (1..ClipRepair::kMaxRun;
//      magstride-sil-pack writes it as magstride-eval converts it; 0: the
//      default, 80 ms at the header's rate)          94 2 zero
// Versions 1 (64 bytes, before the lever) and 2 (80 bytes, before the clip
// repair) are refused: streams are made on the fly from recordings by
// magstride-sil-pack, none is kept.
// Record (72 bytes):
//   0  i64 time_us
//   8  6 x f32 left accel [m/s^2], gyro [rad/s];  32  6 x f32 right
//   56 3 x f32 magnetometer [uT]
//   68 u8 flags: bit0 magnetometer sample valid; bit1 no left IMU sample,
//      bit2 no right IMU sample (the link to that boot lost: its six values
//      are not a reading); bits 3-7 zero
//   69 u16 magnetometer sample age [us] (PipelineInput::mag_age_us; files
//      written before it carry 0 here: taken at the record's time)  71 zero
// Bits 1-2 took two of flags' bits that were always zero, so the version
// stayed 3: a stream written before them reads as before (every IMU sample
// present).
#pragma once

#include <cstddef>
#include <cstdint>

#include "common/pipeline/nav_pipeline.h"

namespace magstride {

struct SilHeader {
  static constexpr size_t kBytes = 96;
  static constexpr size_t kRecordBytes = 72;
  float rate_hz = 400.f, latitude_rad = 0.f;
  uint8_t mode = 0, feet_present = 3;
  uint16_t fit_delay_samples = 0;
  float magnet_pos_left_body_m[3] = {0, 0, 0};
  float magnet_axis_left_body[3] = {0, 0, 1};
  float magnetometer_pos_right_body_m[3] = {0, 0, 0};
  float magnet_moment_Am2 = 0.f;
  uint32_t records = 0;
  float forefoot_lever_b_m[3] = {0, 0, 0};
  float gyro_clip_radps = 0.f;
  float accel_clip_mps2[3] = {0, 0, 0};
  uint16_t clip_max_run = 0;
};

// False for a wrong magic/version/size or non-finite values.
bool decode_sil_header(const uint8_t* p, size_t n, SilHeader& h);
void encode_sil_header(const SilHeader& h, uint8_t out[SilHeader::kBytes]);

// Any values, finite or not, are passed on as they are: the pipeline's
// sample screen (common/pipeline/sample_screen.h) is the one rule that drops
// and counts them. False only for a record whose structure is not this
// layout's (a flags bit 3-7 or byte 71 set: a misaligned or foreign stream);
// then `in` is unchanged. The flags' bits 1-2 become imu_valid false.
bool decode_sil_record(const uint8_t* p, PipelineInput<float>& in);
// Writes imu_valid false as bits 1-2 (the six values as given).
void encode_sil_record(const PipelineInput<float>& in, uint8_t out[SilHeader::kRecordBytes]);

// The navigation configuration a stream asks for is built in
// common/pipeline/pipeline_defaults.h (sil_pipeline_config): this code only
// reads and writes the format.

}  // namespace magstride
