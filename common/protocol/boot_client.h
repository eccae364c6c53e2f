// The host's half of the bootloader protocol (boot_protocol.h): what
// `magstride flash` and tools/flash-faults run against one boot, over any
// link that moves CanFrames (SocketCAN on the bench, a simulated bus in the
// fault tool). Embedded rules: no heap, no exceptions, bounded loops; every
// wait is bounded by the link's clock.
//
// WHAT THE HOST DOES, IN ORDER
//
//   1. wait_for_hello: the host has held BOOT and pulsed RESET (or not: the
//      boot may already wait). Until a BootHello of this node arrives it
//      sends kQuery page 0 every kHelloPeriodMs, so a boot that is already
//      waiting shows itself at once; the hello gives the hardware id (the
//      caller checks it against the image's) and the flags.
//   2. query page 0 / 1 / 2: the installed application's version (the caller
//      refuses a downgrade), the calibration's CRC-32, the staged prefix.
//   3. begin(target, image_bytes, tag): the boot erases staging, or keeps a
//      staged prefix of the same target, size and tag (image_tag(): the
//      first 3 bytes of the payload's SHA-256, little-endian u24) and answers
//      the offset to resume from (within begin_timeout_ms, default 10 s: a
//      fresh staging may be erased before the answer).
//   4. send_image from that offset: per segment (kSegmentBytes), one kSegment
//      request (offset, CRC-32/IEEE of the segment) then ceil(n / 7)
//      BootData frames, then the reply. kCrcMismatch, kMissingData or no
//      reply within reply_timeout_ms: the segment is sent again, up to
//      kSegmentRetries times in a row. The boot is the authority on where the
//      transfer stands: a kOk reply whose next_offset is this segment's end
//      moves on; a kBadRequest whose next_offset is a later segment boundary
//      inside the image (the boot already has this segment: its first reply
//      was lost) moves to that offset. Anything else is an error of the boot
//      (kBootError, with its BootStatus and the offset).
//   5. verify: the boot checks the staged image (complete, header, hardware
//      id, digest, signature).
//   6. install: the boot copies staging into the slot and checks the slot;
//      the answer comes when done (install_timeout_ms, default 30 s; the
//      request is sent once more if no answer came: install is idempotent).
//   7. the calibration image the same way (steps 3-6), if any.
//   8. start (kStart), when no GPIO line can release BOOT and reset: the boot
//      checks the application and jumps.
//
// Every request is preceded by a drain of what the link holds (a late reply
// to an earlier request must not be taken for this one's), and only this
// node's BootReply to this opcode (and, for kQuery, page) answers it; every
// other frame (other nodes, hellos during a transfer, application frames) is
// ignored. Requests other than kSegment and kInstall are sent up to
// kRequestAttempts times when no answer comes (they are idempotent).
#pragma once

#include <cstddef>
#include <cstdint>

#include "common/protocol/boot_protocol.h"
#include "common/protocol/can_protocol.h"

namespace magstride::boot {

// The link to the bus. receive() returns false when nothing came within
// timeout_ms (0: only what is already queued). now_ms() is a monotonic clock
// (it may wrap: only differences are used).
class BootLink {
 public:
  virtual bool send(const CanFrame& f) = 0;
  virtual bool receive(CanFrame* out, uint32_t timeout_ms) = 0;
  virtual uint32_t now_ms() = 0;

 protected:
  ~BootLink() = default;
};

enum class StepStatus : uint8_t {
  kOk = 0,
  kNoAnswer,   // wait_for_hello: no hello (nor any answer) from this node
  kTimeout,    // a request got no reply in time (after its retries)
  kBootError,  // the boot answered a status other than kOk: StepResult::boot
  kBadReply,   // a reply whose fields make no sense (offset outside the image, ...)
  kLinkError,  // send() failed
};
const char* step_status_name(StepStatus s);  // "ok", "no_answer", ...

struct StepResult {
  StepStatus status = StepStatus::kOk;
  BootStatus boot = BootStatus::kOk;  // kBootError: the boot's answer
  Opcode op = Opcode::kQuery;         // the request that failed (or the last one)
  const char* detail = "";            // a static phrase saying what happened
  uint32_t offset = 0;                // begin: resume offset; send_image: where it stopped (or the end)
  uint32_t retries = 0;               // send_image: segments sent again (in total)
  bool ok() const { return status == StepStatus::kOk; }
};

// Progress of send_image: bytes of the image the boot holds, of total.
using ProgressFn = void (*)(void* context, uint32_t done_bytes, uint32_t total_bytes);

constexpr uint32_t kDefaultReplyTimeoutMs = 500;
constexpr uint32_t kDefaultBeginTimeoutMs = 10000;   // a fresh staging may be erased before the answer
constexpr uint32_t kDefaultVerifyTimeoutMs = 5000;    // SHA-256 + Ed25519 of a full slot on the M7
constexpr uint32_t kDefaultInstallTimeoutMs = 30000;  // erase + copy + check of a full slot
constexpr int kSegmentRetries = 3;                    // a segment is sent at most 1 + 3 times in a row
constexpr int kRequestAttempts = 3;

// The image tag kBegin carries: payload_sha256[0..2] (header bytes 32..34) as
// a little-endian u24.
uint32_t image_tag(const uint8_t* header);
// The image's target from its header (byte 12); kNone if not 1 or 2.
ImageTarget image_target(const uint8_t* header);

class BootClient {
 public:
  BootClient(int node, BootLink& link) : node_(node), link_(link) {}

  void set_reply_timeout_ms(uint32_t ms) { reply_timeout_ms_ = ms; }
  void set_begin_timeout_ms(uint32_t ms) { begin_timeout_ms_ = ms; }
  void set_verify_timeout_ms(uint32_t ms) { verify_timeout_ms_ = ms; }
  void set_install_timeout_ms(uint32_t ms) { install_timeout_ms_ = ms; }
  int node() const { return node_; }

  StepResult wait_for_hello(uint32_t timeout_ms, Hello* out);
  StepResult query(QueryPage page, Reply* out);
  // *resume_offset: where send_image starts (0: a fresh staging).
  StepResult begin(ImageTarget target, uint32_t image_bytes, uint32_t tag, uint32_t* resume_offset);
  StepResult send_image(const uint8_t* image, uint32_t image_bytes, uint32_t from_offset, ProgressFn progress,
                        void* context);
  StepResult verify();
  StepResult install();
  StepResult start();

  // begin + send_image + verify + install of one image (header + payload);
  // the result names the failing step (op). *resumed_from: begin's offset.
  StepResult flash_image(const uint8_t* image, uint32_t image_bytes, ProgressFn progress, void* context,
                         uint32_t* resumed_from);

  // Frames sent and segments sent (for tests and the fault tool's figures).
  uint32_t frames_sent() const { return frames_sent_; }
  uint32_t segments_sent() const { return segments_sent_; }
  // Application frames (types 1-10) of this node seen by the last
  // wait_for_hello: the application runs instead of the bootloader.
  uint32_t application_frames_seen() const { return app_frames_seen_; }

 private:
  bool send(const CanFrame& f);
  void drain();
  // Sends r (drained first) up to attempts times; the first matching reply
  // within timeout_ms of each send is *out.
  StepResult request(const Request& r, uint32_t timeout_ms, int attempts, Reply* out);
  // Waits for this node's reply to op (and page for kQuery) for timeout_ms.
  bool wait_reply(Opcode op, QueryPage page, uint32_t timeout_ms, Reply* out);
  StepResult send_segment(const uint8_t* image, uint32_t image_bytes, uint32_t offset, Reply* out);

  int node_;
  BootLink& link_;
  uint32_t reply_timeout_ms_ = kDefaultReplyTimeoutMs;
  uint32_t begin_timeout_ms_ = kDefaultBeginTimeoutMs;
  uint32_t verify_timeout_ms_ = kDefaultVerifyTimeoutMs;
  uint32_t install_timeout_ms_ = kDefaultInstallTimeoutMs;
  uint32_t frames_sent_ = 0, segments_sent_ = 0, app_frames_seen_ = 0;
};

}  // namespace magstride::boot
