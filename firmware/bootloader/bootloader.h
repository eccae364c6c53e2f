// The bootloader's logic, the same on the Cortex-M7, in the posix port and in
// tools/flash-faults: the requests of boot_protocol.h against a BootFlash laid
// out as flash_map.h says, the journal (journal.h) and the image check
// (image_check.h). No heap, no exceptions; all state is in this object (the
// segment buffer is its largest part, kSegmentBytes).
//
// POWER SAFETY (every state a reset can leave is "old image", "new image" or
// "copy to finish"):
//   - a transfer writes staging only; the slot being replaced is written by
//     kInstall alone, and only after kVerify passed on the staged image;
//   - kInstall writes the install record (pending) before it erases the slot
//     and the done mark after the slot passed the check; at_reset finds a
//     pending install and finishes it from staging (after checking staging
//     again), then marks it done even when staging no longer checks (the slot
//     is then checked like any other);
//   - nothing starts that fails check_image (at_reset and kStart both check).
//
// A SEGMENT (kSegment, then its BootData frames index 0, 1, ... in order):
//   offset not the staged prefix       -> kBadRequest, next_offset = prefix
//   a frame out of order, or none for
//   kSegmentGapTimeoutMs (poll)        -> kMissingData, the segment dropped
//   CRC-32 of the bytes differs        -> kCrcMismatch
//   programmed (word-aligned, read back
//   and compared), then its done mark  -> kOk, next_offset = its end
//   a program or read-back failure     -> kFlashError, and staging cleared
//                                         (the next kBegin starts afresh)
// A failed kVerify clears staging (the journal's record and marks), and so
// does a finished install: the next kBegin of an image with the same target,
// size and tag (another header on the same payload: the tag is the payload's
// digest) must not resume into bytes rejected or already installed. A kInstall
// repeated after a successful one (its answer lost) is answered kOk.
// A kVerify repeated after a refusal (its answer lost) hears the refusal
// again, not kNotComplete.
// Left: a transfer cut before its end, then another header on the same
// payload, resumes into the first header and fails kVerify once (staging is
// then cleared, and the next attempt starts afresh).
#pragma once

#include <cstdint>

#include "common/protocol/boot_protocol.h"
#include "common/protocol/firmware_image.h"
#include "firmware/bootloader/boot_port.h"
#include "firmware/bootloader/journal.h"

namespace magstride::boot {

struct BootConfig {
  int node = 0;
  uint32_t hardware_id = 0;
  const uint8_t* public_key = nullptr;  // image::kPublicKeyBytes (32)
};

enum class BootDecision : uint8_t { kStartApplication, kWait };

class Bootloader {
 public:
  Bootloader(BootFlash& flash, BootCan& can, const BootConfig& config);

  // Finishes a cut install, checks the slots; starts the application when it
  // is valid and BOOT is not selected, else waits (a hello now, then every
  // kHelloPeriodMs from poll).
  BootDecision at_reset(bool boot_select, uint32_t now_ms);
  void on_frame(const CanFrame& f, uint32_t now_ms);
  void poll(uint32_t now_ms);

  // kStart was answered kOk (the application passed the check): the port
  // leaves for the application.
  bool start_requested() const { return start_requested_; }
  // The port could not start it after all: back to waiting (kStartFailed).
  void start_failed(uint32_t now_ms);
  // While waiting: a hello now, the next kHelloPeriodMs later (a port whose
  // bus opens after at_reset).
  void say_hello(uint32_t now_ms);

  bool application_valid() const { return app_valid_; }
  bool calibration_valid() const { return cal_valid_; }
  bool install_resumed() const { return install_resumed_; }
  const image::Header& application_header() const { return app_header_; }
  const image::Header& calibration_header() const { return cal_header_; }
  uint32_t staged_bytes() const { return staged_bytes_; }

 private:
  struct SegmentRx {
    bool active = false;
    uint32_t offset = 0, length = 0, crc32 = 0;
    uint32_t last_frame_ms = 0;
    int next_index = 0;
  };

  void load_staging();
  void finish_cut_install();
  void check_slots();
  const Region& slot_of(ImageTarget t) const;
  BootStatus check_slot(ImageTarget t, image::Header* h);
  BootStatus copy_staging_to_slot();
  BootStatus install_staged();
  void clear_staging();
  void begin_waiting(WaitReason reason, uint32_t now_ms);
  void send_hello();
  void reply(const Reply& r);
  void reply_status(Opcode op, BootStatus s);
  void reply_segment(BootStatus s, uint32_t next_offset);

  void handle_request(const Request& r, uint32_t now_ms);
  void handle_query(QueryPage page);
  void handle_begin(const Request& r);
  BootStatus fresh_staging(const StagingRecord& rec);
  void handle_segment(const Request& r, uint32_t now_ms);
  void handle_data(uint8_t index, const uint8_t bytes[kDataBytesPerFrame], uint32_t now_ms);
  void finish_segment();
  void handle_verify();
  void handle_install();
  void handle_start();

  BootFlash& flash_;
  BootCan& can_;
  BootConfig config_;
  Journal journal_;

  bool waiting_ = false, start_requested_ = false, install_resumed_ = false;
  WaitReason wait_reason_ = WaitReason::kBootSelect;
  uint32_t last_hello_ms_ = 0;

  bool app_valid_ = false, cal_valid_ = false;
  image::Header app_header_, cal_header_;

  bool staging_valid_ = false, staged_verified_ = false;
  bool installed_ = false;  // the last kInstall since the last kBegin succeeded
  BootStatus verify_refusal_ = BootStatus::kOk;  // the last kVerify's refusal since the last kBegin
  StagingRecord staging_;
  uint32_t staged_bytes_ = 0;  // the contiguous prefix in staging (done marks)

  SegmentRx rx_;
  uint8_t segment_[kSegmentBytes];
};

}  // namespace magstride::boot
