// The bootloader's CAN protocol: how a host puts a firmware image (or the
// magnet's calibration blob) into one boot on a shared bus. Types 16-19 of
// can_protocol.h's identifier space (16-31 are kept for the bootloader), so
// the node addressing is the application's:
//
//   id = type << 6 | node        standard 11-bit frames, DLC 8 always
//
//   type 16 BootRequest   host -> boot   one command (byte 0: the opcode)
//   type 17 BootData      host -> boot   the bytes of the segment announced
//   type 18 BootReply     boot -> host   one answer per request
//   type 19 BootHello     boot -> host   on entry, then every kHelloPeriodMs
//                                        while the bootloader waits
//
// No E2E header (unlike types 1-10): every byte of an image is covered by its
// segment's CRC-32, the whole by the SHA-256 digest in the image header, and
// requests are answered one at a time, so a lost or corrupted frame shows as
// a CRC mismatch or a timeout, and the host sends the segment again.
//
// All multi-byte fields little-endian; u24 = 3 bytes. Unused bytes are 0.
//
// BootRequest (type 16)
//   byte 0 opcode
//   kQuery   1   byte 1 page: 0 application, 1 calibration, 2 staging
//   kBegin   2   byte 1 target (ImageTarget), bytes 2-4 image_bytes u24 (the
//                whole image file: header + payload), bytes 5-7 image_tag u24
//                (the first 3 bytes of the payload digest): the boot resumes
//                a staged prefix only of the same target, size and tag
//   kSegment 3   bytes 1-3 offset u24 (a multiple of kSegmentBytes), bytes
//                4-7 crc32 u32 (CRC-32/IEEE of the segment's bytes); the
//                segment is min(kSegmentBytes, image_bytes - offset) bytes,
//                sent next as ceil(n / 7) BootData frames
//   kVerify  4   checks the staged image: complete, header, hardware id,
//                digest, signature
//   kInstall 5   copies the verified staged image into its slot (power-safe:
//                docs/bootloader.md), then checks the slot; answered when done
//   kStart   6   leaves the bootloader for the application (checked first)
//
// BootData (type 17)
//   byte 0 index u8 of this frame in the segment (0, 1, ... in order)
//   bytes 1-7 the segment's bytes 7 i .. 7 i + 6 (the last frame: zero-padded)
//
// BootReply (type 18)
//   byte 0 opcode answered, byte 1 status (BootStatus), bytes 2-7 by opcode:
//   kQuery         byte 7 the page answered; bytes 2-6 as the page says:
//   kQuery page 0  bytes 2-4 version major, minor, patch of the valid
//                  application (0xFF 0xFF 0xFF: none), byte 5 flags (kHello*)
//   kQuery page 1  bytes 2-5 crc32 u32 of the valid calibration blob (0: none)
//   kQuery page 2  bytes 2-4 staged_bytes u24 (the contiguous prefix already
//                  in staging), byte 5 staged target
//   kBegin         bytes 2-4 resume_offset u24 (0: a fresh staging)
//   kSegment       bytes 2-4 next_offset u24: the offset the boot expects next
//                  (this segment's end when kOk; its start otherwise)
//   others         status only
//
// BootHello (type 19)
//   byte 0 hello_version (kBootProtocolVersion), byte 1 flags (HelloFlag),
//   bytes 2-5 hardware_id u32, byte 6 wait_reason (WaitReason), byte 7 0
#pragma once

#include <cstddef>
#include <cstdint>

#include "common/protocol/can_protocol.h"

namespace magstride::boot {

constexpr uint8_t kBootProtocolVersion = 1;
constexpr int kTypeRequest = 16, kTypeData = 17, kTypeReply = 18, kTypeHello = 19;
constexpr uint32_t kSegmentBytes = 1024;
constexpr int kDataBytesPerFrame = 7;
constexpr int kMaxFramesPerSegment = (kSegmentBytes + kDataBytesPerFrame - 1) / kDataBytesPerFrame;  // 147
constexpr uint32_t kMaxImageBytes = 0xFFFFFFu;  // u24
constexpr uint32_t kHelloPeriodMs = 200;
// The boot drops a segment whose next data frame is this late and answers
// kMissingData: the host's cue to send the segment again.
constexpr uint32_t kSegmentGapTimeoutMs = 100;

constexpr uint32_t boot_can_id(int type, int node) {
  return (static_cast<uint32_t>(type) << 6) | (static_cast<uint32_t>(node) & can::kNodeMask);
}

enum class ImageTarget : uint8_t { kNone = 0, kApplication = 1, kCalibration = 2 };
enum class Opcode : uint8_t { kQuery = 1, kBegin = 2, kSegment = 3, kVerify = 4, kInstall = 5, kStart = 6 };
enum class QueryPage : uint8_t { kApplication = 0, kCalibration = 1, kStaging = 2 };

enum class BootStatus : uint8_t {
  kOk = 0,
  kBadRequest = 1,     // unknown opcode, out of order, or bad fields
  kBadTarget = 2,
  kTooLarge = 3,       // the image does not fit its slot
  kCrcMismatch = 4,    // the segment's bytes do not match its CRC-32
  kMissingData = 5,    // a data frame missing or out of order
  kFlashError = 6,     // erase, program or read-back failed
  kBadHeader = 7,      // magic, format, size or target of the header
  kWrongHardware = 8,  // the image is for another board
  kDigestMismatch = 9,
  kBadSignature = 10,
  kNotComplete = 11,   // verify or install before every segment is in
  kNoValidImage = 12,  // start with no valid application
};
constexpr int kBootStatusCount = 13;
const char* boot_status_name(BootStatus s);  // "ok", "bad_request", ...

enum HelloFlag : uint8_t {
  kHelloAppValid = 1u << 0,          // a valid application is in its slot
  kHelloCalibrationValid = 1u << 1,
  kHelloInstallResumed = 1u << 2,    // an install cut by a reset was finished at this start
};
enum class WaitReason : uint8_t { kBootSelect = 0, kNoValidApplication = 1, kStartFailed = 2 };

struct Request {
  Opcode op = Opcode::kQuery;
  QueryPage page = QueryPage::kApplication;          // kQuery
  ImageTarget target = ImageTarget::kNone;           // kBegin
  uint32_t image_bytes = 0, image_tag = 0;           // kBegin (u24 each)
  uint32_t offset = 0, crc32 = 0;                    // kSegment
};
struct Reply {
  Opcode op = Opcode::kQuery;
  BootStatus status = BootStatus::kOk;
  uint8_t version[3] = {0xFF, 0xFF, 0xFF};  // kQuery page 0
  uint8_t flags = 0;                         // kQuery page 0
  uint32_t calibration_crc = 0;              // kQuery page 1
  uint32_t offset = 0;                       // kQuery page 2 (staged_bytes), kBegin, kSegment
  ImageTarget target = ImageTarget::kNone;   // kQuery page 2
  QueryPage page = QueryPage::kApplication;  // kQuery: the page answered
};
struct Hello {
  uint8_t version = kBootProtocolVersion;
  uint8_t flags = 0;
  uint32_t hardware_id = 0;
  WaitReason reason = WaitReason::kBootSelect;
};

CanFrame encode_request(const Request& r, int node);
CanFrame encode_data(uint8_t index, const uint8_t* bytes, size_t n, int node);  // n <= 7
CanFrame encode_reply(const Reply& r, int node);
CanFrame encode_hello(const Hello& h, int node);

// Each returns false for a frame that is not of its type and node (extended,
// remote, error or FD frames, DLC != 8) or has fields out of range.
bool decode_request(const CanFrame& f, int node, Request* out);
bool decode_data(const CanFrame& f, int node, uint8_t* index, uint8_t bytes[7]);
bool decode_reply(const CanFrame& f, int node, Reply* out);
bool decode_hello(const CanFrame& f, int node, Hello* out);

// The bytes of the segment at offset in an image of image_bytes (0 past the end).
constexpr uint32_t segment_length(uint32_t offset, uint32_t image_bytes) {
  return offset >= image_bytes ? 0u
         : (image_bytes - offset < kSegmentBytes ? image_bytes - offset : kSegmentBytes);
}
constexpr int frames_for(uint32_t segment_bytes) {
  return static_cast<int>((segment_bytes + kDataBytesPerFrame - 1) / kDataBytesPerFrame);
}

}  // namespace magstride::boot
