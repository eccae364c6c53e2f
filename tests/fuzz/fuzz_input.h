// The byte layouts the fuzz targets read their inputs in, shared with the seed
// generator (make_seed_corpus.cpp) so seeds and targets cannot drift apart.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "common/protocol/can_protocol.h"

namespace magstride {
namespace fuzz {

// One frame as 14 bytes: id (u32, little-endian), len, flags, data[8]. The
// raw id and flags (not just valid ones) so the decoder's refusals are fuzzed
// too; a short input reads as zeros.
constexpr size_t kFrameBytes = 14;

inline CanFrame frame_from_bytes(const uint8_t* p, size_t n) {
  uint8_t b[kFrameBytes] = {};
  std::memcpy(b, p, n < kFrameBytes ? n : kFrameBytes);
  CanFrame f;
  f.id = static_cast<uint32_t>(b[0]) | static_cast<uint32_t>(b[1]) << 8 | static_cast<uint32_t>(b[2]) << 16 |
         static_cast<uint32_t>(b[3]) << 24;
  f.len = b[4];
  f.flags = b[5];
  std::memcpy(f.data, b + 6, 8);
  return f;
}

inline void frame_to_bytes(const CanFrame& f, uint8_t out[kFrameBytes]) {
  for (int i = 0; i < 4; ++i) out[i] = static_cast<uint8_t>(f.id >> (8 * i));
  out[4] = f.len;
  out[5] = f.flags;
  std::memcpy(out + 6, f.data, 8);
}

// A cursor over the input that reads zeros once it runs out, so every input
// is a complete program for the receiver target.
struct Reader {
  const uint8_t* p;
  size_t n;
  size_t i = 0;
  bool done() const { return i >= n; }
  uint8_t u8() { return i < n ? p[i++] : 0; }
  uint16_t u16() { return static_cast<uint16_t>(u8() | u8() << 8); }
  uint32_t u32() { return static_cast<uint32_t>(u16()) | static_cast<uint32_t>(u16()) << 16; }
  uint64_t u64() { return static_cast<uint64_t>(u32()) | static_cast<uint64_t>(u32()) << 32; }
};

// The receiver target's operations (the low 3 bits of an op byte); every op
// but kOpJump and kOpReset first steps the time by dt i16 (x 1 ms):
//   kOpFrame      dt, type u8 (mod 11: 0 is a type this version lacks), node u8
//                 (mod 64), counter u8 (mod 16), spoil u8 (0 none; 1 one bit
//                 flipped; 2 DLC; 3 version; 4 extended; 5 remote; other: none),
//                 signal u32 (spread over every type's signals)
//   kOpRawFrame   dt, then one frame as 14 bytes (above)
//   kOpStale      dt, then check_stale at the new time
//   kOpJump       dt i32 (x 1 us): large or small steps, backwards too
//   kOpReset      reset()
// Op codes 5..7 read as kOpFrame: valid frames are what reaches the counter
// logic, so they get most of the op space.
enum Op : uint8_t { kOpFrame = 0, kOpRawFrame = 1, kOpStale = 2, kOpJump = 3, kOpReset = 4 };
// The time the program starts at: the first 8 bytes, modulo 1e18 us (the
// largest a candump timestamp, 12 digits of seconds, can be), so the times
// the receiver sees stay in the range a log or a clock gives it.
constexpr uint64_t kMaxStartUs = 1000000000000000000ull;

// The recording target's input: the CSV, then optionally a NUL byte and the
// JSON sidecar (no NUL: no sidecar file). A NUL in a CSV is the bench target's
// to try, which reads its input whole.
constexpr char kSidecarSeparator = '\0';

}  // namespace fuzz
}  // namespace magstride
