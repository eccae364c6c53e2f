#include "firmware/bootloader/journal.h"

#include "common/field/calibration_blob.h"
#include "common/protocol/little_endian.h"

namespace magstride::boot {
namespace {

void record_words(uint32_t mark, const StagingRecord& r, uint32_t w[kRecordWords]) {
  w[0] = mark;
  w[1] = static_cast<uint32_t>(r.target);
  w[2] = r.image_bytes;
  w[3] = r.image_tag;
  uint8_t bytes[16];
  for (uint32_t i = 0; i < 4; ++i) le::put_u32(bytes + 4 * i, w[i]);
  w[4] = crc32_ieee(bytes, sizeof bytes);
}

uint32_t staging_pages(const FlashLayout& l) { return l.journal.bytes / l.page_bytes - 1u; }

}  // namespace

bool same_record(const StagingRecord& a, const StagingRecord& b) {
  return a.target == b.target && a.image_bytes == b.image_bytes && a.image_tag == b.image_tag;
}

bool program_word(BootFlash& flash, uint32_t offset, uint32_t value) {
  uint8_t bytes[kFlashWordBytes];
  le::put_u32(bytes, value);
  if (!flash.program(offset, bytes, kFlashWordBytes)) return false;
  uint32_t back = 0;
  return read_word(flash, offset, &back) && back == value;
}

bool read_word(BootFlash& flash, uint32_t offset, uint32_t* value) {
  uint8_t bytes[kFlashWordBytes];
  if (!flash.read(offset, bytes, kFlashWordBytes)) return false;
  *value = le::get_u32(bytes);
  return true;
}

uint32_t Journal::segment_capacity() const {
  const FlashLayout& l = flash_.layout();
  const uint32_t words = staging_pages(l) * l.page_bytes / kFlashWordBytes;
  const uint32_t capacity = words > kFirstMarkWord ? words - kFirstMarkWord : 0u;
  return capacity < kMaxSegments ? capacity : kMaxSegments;
}

uint32_t Journal::staging_word(uint32_t w) const { return flash_.layout().journal.offset + w * kFlashWordBytes; }

uint32_t Journal::install_word(uint32_t w) const {
  const FlashLayout& l = flash_.layout();
  return l.journal.end() - l.page_bytes + w * kFlashWordBytes;
}

bool Journal::read_record(uint32_t first, uint32_t mark, StagingRecord* out) {
  uint32_t got[kRecordWords];
  for (uint32_t i = 0; i < kRecordWords; ++i) {
    if (!read_word(flash_, first + i * kFlashWordBytes, &got[i])) return false;
  }
  StagingRecord r;
  r.target = static_cast<ImageTarget>(got[1] & 0xFFu);
  r.image_bytes = got[2];
  r.image_tag = got[3];
  uint32_t want[kRecordWords];
  record_words(mark, r, want);
  for (uint32_t i = 0; i < kRecordWords; ++i) {
    if (got[i] != want[i]) return false;
  }
  *out = r;
  return true;
}

bool Journal::write_record(uint32_t first, uint32_t mark, const StagingRecord& r) {
  uint32_t w[kRecordWords];
  record_words(mark, r, w);
  // Mark first, CRC last: a record cut anywhere fails the CRC.
  for (uint32_t i = 0; i < kRecordWords; ++i) {
    if (!program_word(flash_, first + i * kFlashWordBytes, w[i])) return false;
  }
  return true;
}

bool Journal::read_staging(StagingRecord* out) { return read_record(staging_word(0), kStagingRecordMark, out); }

bool Journal::clear_staging() {
  const FlashLayout& l = flash_.layout();
  for (uint32_t p = 0; p < staging_pages(l); ++p) {
    if (!flash_.erase_page(l.journal.offset + p * l.page_bytes)) return false;
  }
  return true;
}

bool Journal::write_staging(const StagingRecord& r) { return write_record(staging_word(0), kStagingRecordMark, r); }

uint32_t Journal::done_segments(uint32_t segments) {
  const uint32_t n = segments < segment_capacity() ? segments : segment_capacity();
  for (uint32_t k = 0; k < n; ++k) {
    uint32_t w = 0;
    if (!read_word(flash_, staging_word(kFirstMarkWord + k), &w) || w != (kSegmentDoneMark | k)) return k;
  }
  return n;
}

bool Journal::mark_segment(uint32_t index) {
  if (index >= segment_capacity()) return false;
  return program_word(flash_, staging_word(kFirstMarkWord + index), kSegmentDoneMark | index);
}

InstallState Journal::read_install(StagingRecord* out) {
  if (!read_record(install_word(0), kInstallRecordMark, out)) return InstallState::kNone;
  uint32_t done = 0;
  if (!read_word(flash_, install_word(kInstallDoneWord), &done)) return InstallState::kPending;
  return done == kInstallDoneMark ? InstallState::kDone : InstallState::kPending;
}

bool Journal::write_install_pending(const StagingRecord& r) {
  if (!flash_.erase_page(install_word(0))) return false;
  return write_record(install_word(0), kInstallRecordMark, r);
}

bool Journal::write_install_done() { return program_word(flash_, install_word(kInstallDoneWord), kInstallDoneMark); }

}  // namespace magstride::boot
