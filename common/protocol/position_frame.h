// Position frames on CAN (classic, 8-byte payloads), until the CAN issue
// defines the real protocol: every encoder goes through this one interface,
// which that issue will replace. All fields little-endian.
//
//   id 0x100 + foot  position:  i32 x_mm, i32 y_mm          (navigation frame, ENU)
//   id 0x110 + foot  position:  i32 z_mm, i16 yaw_mrad, u8 seq, u8 flags
//                    flags: bit0 aligned, bit1 in stance
//   id 0x120         health:    u16 missed_deadlines, u16 fits_applied,
//                               u16 fault_flags, u8 late_fits, u8 seq
//
// And one line of a candump log (can-utils' `candump -l` format):
//   (SSSSSSSSSS.UUUUUU) IFACE ID#HEXDATA
#pragma once

#include <cstddef>
#include <cstdint>

namespace magstride {

struct CanFrame {
  uint32_t id = 0;
  uint8_t len = 0;
  uint8_t data[8] = {0, 0, 0, 0, 0, 0, 0, 0};
};

enum FaultFlag : uint16_t {
  kFaultImuLeft = 1u << 0,    // the remote (magnet boot) IMU: read error or link lost
  kFaultImuRight = 1u << 1,
  kFaultMag = 1u << 2,        // magnetometer read error
  kFaultMagSaturated = 1u << 3,
  kFaultStuckSensor = 1u << 4,
  kFaultWatchdog = 1u << 5,   // the last reset was the watchdog's
  kFaultInput = 1u << 6,      // the sample source failed (SIL: bad stream)
};

struct FootFrameData {
  float pos_m[3] = {0, 0, 0};
  float yaw_rad = 0;
  bool aligned = false, in_stance = false;
};

struct HealthFrameData {
  uint32_t missed_deadlines = 0, fits_applied = 0, late_fits = 0;
  uint16_t fault_flags = 0;
};

// Two frames for one foot. Positions saturate at the int32 range (2,147 km).
void encode_foot_frames(int foot, const FootFrameData& d, uint8_t seq, CanFrame out[2]);
CanFrame encode_health_frame(const HealthFrameData& h, uint8_t seq);

// Writes the candump line (with '\n') into buf; returns its length, or 0 if
// cap is too small (a line needs at most 48 bytes).
size_t format_candump_line(const CanFrame& f, int64_t time_us, const char* iface, char* buf, size_t cap);

}  // namespace magstride
