// The magstride CAN protocol, version 1: what a boot pair (one firefighter)
// sends on a bus that many pairs share. Classic CAN 2.0, 8-byte payloads,
// 11-bit identifiers. The DBC file beside this header
// (common/protocol/magstride.dbc) describes the same frames for CAN tools;
// tests/integration/test_dbc_cantools.py checks the two agree bit for bit.
//
// IDENTIFIERS (11-bit, standard frames)
//
//   id = type << 6 | node          type 0..31 (5 bits), node 0..63 (6 bits)
//
//   Why 11-bit: 64 nodes x 32 types fit, every controller filters standard
//   ids, and a standard frame is 25 bits shorter than an extended one in the
//   worst case (135 against 160 bits with 8 data bytes), which is bus load.
//   The node sits in the low bits (as CANopen's COB-IDs do), so a receiver
//   filters one node with mask 0x03F and one message type with mask 0x7C0;
//   lower types win arbitration: positions before housekeeping. Types 1-10
//   are the application's (below); 16-31 are kept for the bootloader.
//
// EVERY FRAME: DLC 8, an E2E header in bytes 0-1 (AUTOSAR E2E Profile 2)
//
//   byte 0        CRC-8H2F (AUTOSAR: poly 0x2F, init 0xFF, xor-out 0xFF, not
//                 reflected) over bytes 1..7, then the one byte DataID[counter]
//   byte 1        bits 0-3 alive counter (0..15, +1 per frame of this id)
//                 bits 4-7 protocol version (kProtocolVersion)
//   bytes 2-7     the message's signals: little-endian (DBC "@1"); payload
//                 bit b is bit (b % 8) of byte (b / 8); unused bits are 0
//
//   DataID[c] of message type t = 16 t + c (Profile 2's per-counter list).
//   The node is not in it: it is in the identifier, which CAN's own CRC-15
//   protects; the DataID catches a frame of one type taken for another.
//
// MESSAGES (bit positions are payload bits, as in the DBC; i = signed)
// Positions are in the navigation frame: level, z up, origin and +x where
// the boots stood and pointed at alignment (heading is not north-referenced:
// docs/navigation.md).
//
//   type 1 BodyPosition         10 Hz   the pair's mean, navigation frame
//     bits 16-39  x_mm  i24     bits 40-63  y_mm  i24   (+-8,388 m; saturate)
//   type 2 BodyHeight           10 Hz
//     bits 16-39  z_mm  i24
//     bits 40-51  heading u12   turn / 4096 (0.088 deg), 0 = +x,
//                               counter-clockwise (yaw), the feet's mean
//     bits 52-63  sigma_h_cm u12  1-sigma horizontal position uncertainty of
//                               the body, cm (sqrt of the largest eigenvalue of
//                               the body's 2x2 covariance); 4095: >= 40.95 m
//   type 3 Step                 on each stance event (about 4 a second walking)
//     bits 16-47  time_ms u32   boot time of the event
//     bits 48-61  step_count u14  that foot's stance starts since boot (wraps)
//     bit  62     foot          0 left (magnet boot), 1 right (magnetometer boot)
//     bit  63     event         0 stance start (heel strike), 1 stance end
//   type 4 LeftFootPosition      5 Hz   as BodyPosition, the left foot
//   type 5 LeftFootHeight        5 Hz
//     bits 16-39  z_mm  i24     bits 40-51  heading u12 (as BodyHeight)
//     bits 52-63  flags u12     bit 52 aligned, 53 in stance, 54 restarted
//                               after an IMU outage since the last frame
//   type 6 RightFootPosition     5 Hz   type 7 RightFootHeight  5 Hz  (as 4, 5)
//   type 8 Status                1 Hz
//     bits 16-47  time_ms u32   boot time
//     bits 48-63  fault_flags u16  FaultFlag bits, sticky since boot
//   type 9 Health                1 Hz
//     bits 16-31  missed_deadlines u16   bits 32-47  fits_applied u16 (both
//                 saturate at 65535)     bits 48-55  late_fits u8 (saturates)
//     bits 56-59  correction_mode u4 (0 classical, 1 patent, 2 fused, 3 chain)
//     bits 60-61  feet_present u2 (bit 60 left, 61 right)
//     bits 62-63  feet_aligned u2 (bit 62 left, 63 right)
//   type 10 Identity             all pages at start, then each 5 s
//     bits 16-23  page u8 (multiplexer)
//     page 0: bits 24-31 protocol_version u8, 32-39 firmware_major u8,
//             40-47 firmware_minor u8, 48-55 firmware_patch u8
//     page 1: bits 24-55 hardware_id u32
//     page 2: bits 24-55 calibration_crc u32 (CRC-32 of the calibration blob
//             the field model was loaded from; 0: the nominal dipole)
//
// RECEIVER CLASSES (E2eReceiver, per node and message type)
//   ok, crc error, repeated (counter unchanged: data dropped), lost before
//   (counter jumped: the count of frames missed, modulo 16; data used),
//   stale (no frame within the type's timeout: an event, not a frame),
//   wrong length (DLC != 8), unknown id (extended, remote, error or FD frame,
//   or a type this version does not define), unsupported version.
//   Checks in this order: id, length, CRC, version, counter.
#pragma once

#include <cstddef>
#include <cstdint>

namespace magstride {

// One classic CAN frame as every layer passes it (firmware, logs, host).
struct CanFrame {
  enum Flags : uint8_t { kExtended = 1u << 0, kRemote = 1u << 1, kError = 1u << 2, kFd = 1u << 3 };
  uint32_t id = 0;     // 11 bits, or 29 with kExtended
  uint8_t len = 0;     // DLC (FD frames: the byte count, data[] holds the first 8)
  uint8_t flags = 0;   // Flags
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
  kFaultBadSample = 1u << 7,  // the sample screen dropped a sample (value or time) or restarted across a gap
  kFaultNumericReset = 1u << 8,  // a foot's filter lost its numbers and restarted (NavPipeline's guard)
};

namespace can {

constexpr uint8_t kProtocolVersion = 1;
constexpr int kNodeCount = 64;
constexpr uint32_t kNodeMask = 0x03Fu;
constexpr uint32_t kTypeMask = 0x7C0u;

enum class MsgType : uint8_t {
  kBodyPosition = 1,
  kBodyHeight = 2,
  kStep = 3,
  kLeftFootPosition = 4,
  kLeftFootHeight = 5,
  kRightFootPosition = 6,
  kRightFootHeight = 7,
  kStatus = 8,
  kHealth = 9,
  kIdentity = 10,
};
constexpr int kTypeSlots = 16;  // types 0..15 carry E2E (DataID = 16 t + c)

constexpr uint32_t can_id(MsgType t, int node) {
  return (static_cast<uint32_t>(t) << 6) | (static_cast<uint32_t>(node) & kNodeMask);
}
constexpr int node_of(uint32_t id) { return static_cast<int>(id & kNodeMask); }
constexpr int type_of(uint32_t id) { return static_cast<int>((id >> 6) & 0x1Fu); }

// The table every rate and timeout comes from (docs/can-protocol.md has the
// bus load these make). period_ms 0: event-driven, no timeout.
struct MsgInfo {
  MsgType type;
  const char* name;  // as in the DBC, without the node suffix
  uint16_t period_ms;
  uint16_t timeout_ms;
};
// nullptr for a type this version does not define.
const MsgInfo* msg_info(int type);
constexpr int kMsgTypeCount = 10;
extern const MsgInfo kMsgTable[kMsgTypeCount];

// ---- signals, in the units the frames carry (integers: what goes on the wire)

struct PositionSignals {  // types 1, 4, 6
  int32_t x_mm = 0, y_mm = 0;
};
struct BodyHeightSignals {  // type 2
  int32_t z_mm = 0;
  uint16_t heading = 0;     // turn / 4096
  uint16_t sigma_h_cm = 0;  // 4095: unknown or larger
};
struct FootHeightSignals {  // types 5, 7
  enum Flag : uint16_t { kAligned = 1u << 0, kInStance = 1u << 1, kRestarted = 1u << 2 };
  int32_t z_mm = 0;
  uint16_t heading = 0;
  uint16_t flags = 0;  // 12 bits
};
struct StepSignals {  // type 3
  uint32_t time_ms = 0;
  uint16_t step_count = 0;  // 14 bits
  uint8_t foot = 0;         // 0 left, 1 right
  uint8_t event = 0;        // 0 stance start, 1 stance end
};
struct StatusSignals {  // type 8
  uint32_t time_ms = 0;
  uint16_t fault_flags = 0;
};
struct HealthSignals {  // type 9
  uint16_t missed_deadlines = 0, fits_applied = 0;
  uint8_t late_fits = 0;
  uint8_t correction_mode = 0;  // 4 bits
  uint8_t feet_present = 0;     // 2 bits
  uint8_t feet_aligned = 0;     // 2 bits
};
struct IdentitySignals {  // type 10
  uint8_t page = 0;  // 0, 1, 2
  // page 0
  uint8_t protocol_version = 0, firmware_major = 0, firmware_minor = 0, firmware_patch = 0;
  uint32_t hardware_id = 0;      // page 1
  uint32_t calibration_crc = 0;  // page 2
};
constexpr int kIdentityPages = 3;

// One message: the type says which member holds the signals.
struct Message {
  MsgType type = MsgType::kBodyPosition;
  uint8_t node = 0;     // 0..63
  uint8_t counter = 0;  // 0..15 (encode: the caller's, per id)
  uint8_t version = kProtocolVersion;
  PositionSignals position;
  BodyHeightSignals body_height;
  FootHeightSignals foot_height;
  StepSignals step;
  StatusSignals status;
  HealthSignals health;
  IdentitySignals identity;
};

// Saturating conversions from the navigation's floats (NaN gives 0).
int32_t mm_from_m(float m);                 // to the i24 range
uint16_t heading_from_rad(float yaw_rad);   // to 0..4095
uint16_t sigma_cm_from_m(float sigma_m);    // to 0..4095 (NaN, inf: 4095)

// ---- E2E (AUTOSAR Profile 2)

// crc: the result so far, so calls chain; 0 to start (the init 0xFF after the
// xor-out), as crc32_ieee does.
uint8_t crc8_h2f(const uint8_t* data, size_t n, uint8_t crc = 0x00u);  // Crc_CalculateCRC8H2F, chainable
constexpr uint8_t data_id(int type, int counter) {
  return static_cast<uint8_t>((type & 0xF) * 16 + (counter & 0xF));
}
// The CRC byte 0 must hold for this payload (bytes 1..7 as they are).
uint8_t e2e_crc(const uint8_t data[8], int type);

// Encodes the signals, the header (counter, version) and the CRC.
CanFrame encode(const Message& m);

enum class FrameCheck : uint8_t { kOk, kWrongLength, kUnknownId, kCrcError, kUnsupportedVersion };
// Stateless check and decode of one frame; *out is filled when kOk (and the
// header fields when kUnsupportedVersion).
FrameCheck decode(const CanFrame& f, Message* out);

// ---- the receiver: the per-id counter and timeout state

enum class E2eClass : uint8_t {
  kOk = 0,
  kCrcError,
  kRepeated,
  kLostBefore,
  kStale,
  kWrongLength,
  kUnknownId,
  kUnsupportedVersion,
};
constexpr int kE2eClassCount = 8;
const char* e2e_class_name(E2eClass c);  // "ok", "crc_error", "repeated", ...

struct Received {
  E2eClass cls = E2eClass::kOk;
  uint8_t lost = 0;      // kLostBefore: frames missed before this one (1..14; 15 missed reads as repeated)
  bool usable = false;   // the message's data may be used (ok or lost before)
  Message msg;           // valid when usable
};

// Fixed size (64 nodes x 16 types), no heap: the host keeps one per bus.
class E2eReceiver {
 public:
  // Classifies one received frame at time_us (receive time).
  Received on_frame(const CanFrame& f, int64_t time_us);
  // Reports each id whose timeout has run out since its last frame, once per
  // silence (a frame of that id re-arms it). Returns the number reported.
  template <typename F>
  int check_stale(int64_t now_us, F&& report) {
    int n = 0;
    for (int node = 0; node < kNodeCount; ++node)
      for (int t = 0; t < kTypeSlots; ++t) {
        Slot& s = slot_[node][t];
        if (!s.seen || s.stale_reported || s.timeout_us <= 0) continue;
        if (now_us - s.last_us > s.timeout_us) {
          s.stale_reported = true;
          report(node, static_cast<MsgType>(t));
          ++n;
        }
      }
    return n;
  }
  void reset();

 private:
  struct Slot {
    int64_t last_us = 0;
    int32_t timeout_us = 0;
    uint8_t counter = 0;
    bool seen = false;
    bool stale_reported = false;
  };
  Slot slot_[kNodeCount][kTypeSlots];
};

// Worst-case length on the wire of a classic frame with n data bytes, bit
// stuffing included (Davis, Burns, Bril, Lukkien 2007): standard frames
// 8n + 47 + floor((34 + 8n - 1) / 4), extended 8n + 67 + floor((54 + 8n - 1) / 4).
constexpr int worst_case_frame_bits(int n, bool extended) {
  return extended ? 8 * n + 67 + (54 + 8 * n - 1) / 4 : 8 * n + 47 + (34 + 8 * n - 1) / 4;
}

}  // namespace can
}  // namespace magstride
