// The bootloader's journal: what survives a power loss about a transfer and
// an install, in the journal region of flash_map.h, written NOR style (a page
// is erased, then each word of it programmed at most once). A word reads as
// written only when it holds its exact value: a program cut by a power loss
// leaves a word that is neither erased nor the mark, and reads as "not done".
//
// LAYOUT (32-bit little-endian words; w = word index from the page's start)
//
//   Staging pages: all journal pages but the last, one array of words
//     w0      kStagingRecordMark    |
//     w1      target (ImageTarget)  |  the staging record: what staging holds
//     w2      image_bytes           |  (header + payload), written once after
//     w3      image_tag (u24)       |  a fresh kBegin erased staging
//     w4      CRC-32/IEEE of the 16 bytes of w0..w3 (a cut record fails it)
//     w5-w7   erased (reserved)
//     w8 + k  segment k's done mark: kSegmentDoneMark | k, programmed after
//             segment k's bytes were programmed and read back equal
//   The staged prefix is the run of done marks from segment 0: a transfer
//   resumes at its end. Capacity: staging words - 8 segments (board: 1016 of
//   its 288-segment staging; posix: 4088 of 3072).
//
//   Install page: the journal's last page, one record
//     w0      kInstallRecordMark    |
//     w1      target                |  the image being copied from staging
//     w2      image_bytes           |  into its slot (equal to the staging
//     w3      image_tag             |  record when written)
//     w4      CRC-32/IEEE of w0..w3
//     w5      kInstallDoneMark once the slot holds the image and passed the
//             check
//   The page is erased before each install's record, so an install is
//   "none" (erased or cut record: the slot was not touched), "pending" (the
//   copy may be cut: finish it from staging) or "done".
#pragma once

#include <cstdint>

#include "common/protocol/boot_protocol.h"
#include "firmware/bootloader/boot_port.h"

namespace magstride::boot {

constexpr uint32_t kStagingRecordMark = 0x53544731u;  // "1GTS" in memory order
constexpr uint32_t kInstallRecordMark = 0x494E5331u;
constexpr uint32_t kInstallDoneMark = 0x444F4E45u;
constexpr uint32_t kRecordWords = 5;      // w0..w4 of either record
constexpr uint32_t kFirstMarkWord = 8;    // w8: segment 0's mark
constexpr uint32_t kInstallDoneWord = 5;  // w5 of the install page

struct StagingRecord {
  ImageTarget target = ImageTarget::kNone;
  uint32_t image_bytes = 0;
  uint32_t image_tag = 0;
};
bool same_record(const StagingRecord& a, const StagingRecord& b);

enum class InstallState : uint8_t { kNone, kPending, kDone };

class Journal {
 public:
  explicit Journal(BootFlash& flash) : flash_(flash) {}

  // Segments the staging pages can mark (never more than kMaxSegments).
  uint32_t segment_capacity() const;

  // The staging record; false when there is none (erased, cut) or a read failed.
  bool read_staging(StagingRecord* out);
  // Erases the staging pages: no record, no marks.
  bool clear_staging();
  bool write_staging(const StagingRecord& r);
  // Done marks in a row from segment 0, at most `segments`.
  uint32_t done_segments(uint32_t segments);
  bool mark_segment(uint32_t index);

  // *out is filled for kPending and kDone.
  InstallState read_install(StagingRecord* out);
  // Erases the install page, then writes the record (pending).
  bool write_install_pending(const StagingRecord& r);
  bool write_install_done();

 private:
  uint32_t staging_word(uint32_t w) const;  // flash offset of staging word w
  uint32_t install_word(uint32_t w) const;
  bool read_record(uint32_t first_word_offset, uint32_t mark, StagingRecord* out);
  bool write_record(uint32_t first_word_offset, uint32_t mark, const StagingRecord& r);

  BootFlash& flash_;
};

// One word, programmed and read back (false: the program failed or the word
// reads otherwise).
bool program_word(BootFlash& flash, uint32_t offset, uint32_t value);
bool read_word(BootFlash& flash, uint32_t offset, uint32_t* value);

}  // namespace magstride::boot
