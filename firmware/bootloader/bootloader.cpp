#include "firmware/bootloader/bootloader.h"

#include "common/field/calibration_blob.h"
#include "firmware/bootloader/image_check.h"

namespace magstride::boot {
namespace {

constexpr uint32_t kCopyChunkBytes = 256;  // a multiple of kFlashWordBytes and a divisor of page_bytes

constexpr uint32_t round_up(uint32_t n, uint32_t unit) { return (n + unit - 1u) / unit * unit; }

uint32_t segments_of(uint32_t image_bytes) { return (image_bytes + kSegmentBytes - 1u) / kSegmentBytes; }

uint32_t prefix_bytes(uint32_t segments, uint32_t image_bytes) {
  const uint32_t n = segments * kSegmentBytes;
  return n < image_bytes ? n : image_bytes;
}

// Erases the pages covering [offset, offset + n).
bool erase_range(BootFlash& flash, uint32_t offset, uint32_t n) {
  const uint32_t page = flash.layout().page_bytes;
  for (uint32_t at = offset; at < offset + n; at += page) {
    if (!flash.erase_page(at)) return false;
  }
  return true;
}

// Programs n bytes (n a multiple of the word) and reads them back.
bool program_checked(BootFlash& flash, uint32_t offset, const uint8_t* in, uint32_t n) {
  if (!flash.program(offset, in, n)) return false;
  uint8_t back[kCopyChunkBytes];
  for (uint32_t done = 0; done < n;) {
    const uint32_t len = n - done < kCopyChunkBytes ? n - done : kCopyChunkBytes;
    if (!flash.read(offset + done, back, len)) return false;
    for (uint32_t i = 0; i < len; ++i) {
      if (back[i] != in[done + i]) return false;
    }
    done += len;
  }
  return true;
}

}  // namespace

Bootloader::Bootloader(BootFlash& flash, BootCan& can, const BootConfig& config)
    : flash_(flash), can_(can), config_(config), journal_(flash) {}

// ---- reset

BootDecision Bootloader::at_reset(bool boot_select, uint32_t now_ms) {
  start_requested_ = false;
  verify_refusal_ = BootStatus::kOk;
  rx_ = SegmentRx{};
  load_staging();
  finish_cut_install();
  check_slots();
  if (app_valid_ && !boot_select) {
    waiting_ = false;
    return BootDecision::kStartApplication;
  }
  begin_waiting(boot_select ? WaitReason::kBootSelect : WaitReason::kNoValidApplication, now_ms);
  return BootDecision::kWait;
}

void Bootloader::load_staging() {
  staged_verified_ = false;
  staging_valid_ = journal_.read_staging(&staging_);
  const Region& staging = flash_.layout().staging;
  if (staging_valid_ && (slot_of(staging_.target).bytes == 0 || staging_.image_bytes > staging.bytes)) {
    staging_valid_ = false;  // a record this layout cannot hold: treat as none
  }
  staged_bytes_ = staging_valid_
                      ? prefix_bytes(journal_.done_segments(segments_of(staging_.image_bytes)), staging_.image_bytes)
                      : 0u;
}

// A pending install is finished from staging when staging still holds the
// same, whole, valid image; either way it is then marked done, so a staging
// that no longer checks does not make every reset try again.
void Bootloader::finish_cut_install() {
  StagingRecord pending;
  if (journal_.read_install(&pending) != InstallState::kPending) return;
  install_resumed_ = true;
  if (staging_valid_ && same_record(pending, staging_) && staged_bytes_ == staging_.image_bytes) {
    const ImageExpect expect{staging_.target, config_.hardware_id, config_.public_key, staging_.image_bytes};
    if (check_image(flash_, flash_.layout().staging, expect) == BootStatus::kOk) {
      if (copy_staging_to_slot() != BootStatus::kOk) return;  // leave it pending: the next reset tries again
    }
  }
  if (journal_.write_install_done()) clear_staging();
}

void Bootloader::check_slots() {
  app_valid_ = check_slot(ImageTarget::kApplication, &app_header_) == BootStatus::kOk;
  cal_valid_ = check_slot(ImageTarget::kCalibration, &cal_header_) == BootStatus::kOk;
}

const Region& Bootloader::slot_of(ImageTarget t) const {
  static constexpr Region kNoRegion{};
  if (t == ImageTarget::kApplication) return flash_.layout().application;
  if (t == ImageTarget::kCalibration) return flash_.layout().calibration;
  return kNoRegion;
}

BootStatus Bootloader::check_slot(ImageTarget t, image::Header* h) {
  const ImageExpect expect{t, config_.hardware_id, config_.public_key, 0u};
  return check_image(flash_, slot_of(t), expect, h);
}

// ---- install: erase the slot's pages the image needs, copy, read back

BootStatus Bootloader::copy_staging_to_slot() {
  const Region& from = flash_.layout().staging;
  const Region& to = slot_of(staging_.target);
  const uint32_t n = round_up(staging_.image_bytes, kFlashWordBytes);
  if (to.bytes < n || from.bytes < n) return BootStatus::kTooLarge;
  if (!erase_range(flash_, to.offset, n)) return BootStatus::kFlashError;
  uint8_t chunk[kCopyChunkBytes];
  for (uint32_t done = 0; done < n;) {
    const uint32_t len = n - done < kCopyChunkBytes ? n - done : kCopyChunkBytes;
    if (!flash_.read(from.offset + done, chunk, len)) return BootStatus::kFlashError;
    if (!program_checked(flash_, to.offset + done, chunk, len)) return BootStatus::kFlashError;
    done += len;
  }
  image::Header h;
  return check_slot(staging_.target, &h);
}

BootStatus Bootloader::install_staged() {
  if (!journal_.write_install_pending(staging_)) return BootStatus::kFlashError;
  const BootStatus s = copy_staging_to_slot();
  // A failed copy stays pending: the next reset finishes it from staging.
  if (s == BootStatus::kOk && !journal_.write_install_done()) return BootStatus::kFlashError;
  if (s == BootStatus::kOk) {
    clear_staging();  // consumed: another header on the same payload must not resume into it
    installed_ = true;
  }
  check_slots();
  return s;
}

void Bootloader::clear_staging() {
  staging_valid_ = false;
  staged_verified_ = false;
  staged_bytes_ = 0;
  journal_.clear_staging();  // a failure leaves at worst a record whose prefix the next kBegin resumes
}

// ---- waiting

void Bootloader::begin_waiting(WaitReason reason, uint32_t now_ms) {
  waiting_ = true;
  wait_reason_ = reason;
  send_hello();
  last_hello_ms_ = now_ms;
}

void Bootloader::start_failed(uint32_t now_ms) {
  start_requested_ = false;
  begin_waiting(WaitReason::kStartFailed, now_ms);
}

void Bootloader::say_hello(uint32_t now_ms) {
  if (!waiting_ || start_requested_) return;
  send_hello();
  last_hello_ms_ = now_ms;
}

void Bootloader::send_hello() {
  Hello h;
  h.hardware_id = config_.hardware_id;
  h.reason = wait_reason_;
  h.flags = static_cast<uint8_t>((app_valid_ ? kHelloAppValid : 0) | (cal_valid_ ? kHelloCalibrationValid : 0) |
                                 (install_resumed_ ? kHelloInstallResumed : 0));
  can_.send(encode_hello(h, config_.node));
}

void Bootloader::poll(uint32_t now_ms) {
  if (!waiting_ || start_requested_) return;
  if (rx_.active && now_ms - rx_.last_frame_ms > kSegmentGapTimeoutMs) {
    rx_.active = false;
    reply_segment(BootStatus::kMissingData, rx_.offset);
  }
  if (now_ms - last_hello_ms_ >= kHelloPeriodMs) {
    send_hello();
    last_hello_ms_ = now_ms;
  }
}

// ---- frames

void Bootloader::reply(const Reply& r) { can_.send(encode_reply(r, config_.node)); }

void Bootloader::reply_status(Opcode op, BootStatus s) {
  Reply r;
  r.op = op;
  r.status = s;
  reply(r);
}

void Bootloader::reply_segment(BootStatus s, uint32_t next_offset) {
  Reply r;
  r.op = Opcode::kSegment;
  r.status = s;
  r.offset = next_offset;
  reply(r);
}

void Bootloader::on_frame(const CanFrame& f, uint32_t now_ms) {
  if (!waiting_ || start_requested_) return;
  Request r;
  if (decode_request(f, config_.node, &r)) {
    handle_request(r, now_ms);
    return;
  }
  uint8_t index = 0, bytes[kDataBytesPerFrame];
  if (decode_data(f, config_.node, &index, bytes)) handle_data(index, bytes, now_ms);
}

void Bootloader::handle_request(const Request& r, uint32_t now_ms) {
  rx_.active = false;  // any request ends a segment in progress (the host has given up on it)
  switch (r.op) {
    case Opcode::kQuery: handle_query(r.page); break;
    case Opcode::kBegin: handle_begin(r); break;
    case Opcode::kSegment: handle_segment(r, now_ms); break;
    case Opcode::kVerify: handle_verify(); break;
    case Opcode::kInstall: handle_install(); break;
    case Opcode::kStart: handle_start(); break;
  }
}

void Bootloader::handle_query(QueryPage page) {
  Reply r;
  r.op = Opcode::kQuery;
  r.page = page;
  if (page == QueryPage::kApplication) {
    for (int i = 0; i < 3; ++i) r.version[i] = app_valid_ ? app_header_.version[i] : 0xFFu;
    r.flags = static_cast<uint8_t>((app_valid_ ? kHelloAppValid : 0) | (cal_valid_ ? kHelloCalibrationValid : 0) |
                                   (install_resumed_ ? kHelloInstallResumed : 0));
  } else if (page == QueryPage::kCalibration) {
    r.calibration_crc = cal_valid_ ? cal_header_.payload_crc32 : 0u;
  } else {
    r.offset = staged_bytes_;
    r.target = staging_valid_ ? staging_.target : ImageTarget::kNone;
  }
  reply(r);
}

// ---- transfer

void Bootloader::handle_begin(const Request& r) {
  verify_refusal_ = BootStatus::kOk;
  Reply out;
  out.op = Opcode::kBegin;
  const StagingRecord rec{r.target, r.image_bytes, r.image_tag};
  const Region& slot = slot_of(r.target);
  if (slot.bytes == 0) {
    out.status = BootStatus::kBadTarget;
  } else if (r.image_bytes <= image::kHeaderBytes) {
    out.status = BootStatus::kBadRequest;
  } else if (r.image_bytes > slot.bytes || r.image_bytes > flash_.layout().staging.bytes ||
             segments_of(r.image_bytes) > journal_.segment_capacity()) {
    out.status = BootStatus::kTooLarge;
  } else if (staging_valid_ && same_record(rec, staging_)) {
    out.offset = staged_bytes_;  // resume: the same image's prefix is in staging
  } else {
    out.status = fresh_staging(rec);
  }
  staged_verified_ = false;
  installed_ = false;
  reply(out);
}

// Record gone first, then staging erased, then the new record: a cut at any
// point leaves no record (the next kBegin starts afresh) or this one.
BootStatus Bootloader::fresh_staging(const StagingRecord& rec) {
  staging_valid_ = false;
  staged_bytes_ = 0;
  if (!journal_.clear_staging()) return BootStatus::kFlashError;
  if (!erase_range(flash_, flash_.layout().staging.offset, rec.image_bytes)) return BootStatus::kFlashError;
  if (!journal_.write_staging(rec)) return BootStatus::kFlashError;
  staging_ = rec;
  staging_valid_ = true;
  return BootStatus::kOk;
}

void Bootloader::handle_segment(const Request& r, uint32_t now_ms) {
  if (!staging_valid_) {
    reply_segment(BootStatus::kBadRequest, 0u);
    return;
  }
  const uint32_t length = segment_length(r.offset, staging_.image_bytes);
  if (r.offset != staged_bytes_ || length == 0) {
    reply_segment(BootStatus::kBadRequest, staged_bytes_);
    return;
  }
  rx_.active = true;
  rx_.offset = r.offset;
  rx_.length = length;
  rx_.crc32 = r.crc32;
  rx_.next_index = 0;
  rx_.last_frame_ms = now_ms;
}

void Bootloader::handle_data(uint8_t index, const uint8_t bytes[kDataBytesPerFrame], uint32_t now_ms) {
  if (!rx_.active) return;  // the tail of a segment already dropped
  if (index != rx_.next_index) {
    rx_.active = false;
    reply_segment(BootStatus::kMissingData, rx_.offset);
    return;
  }
  const uint32_t at = static_cast<uint32_t>(index) * kDataBytesPerFrame;
  for (uint32_t i = 0; i < static_cast<uint32_t>(kDataBytesPerFrame) && at + i < rx_.length; ++i) {
    segment_[at + i] = bytes[i];
  }
  rx_.last_frame_ms = now_ms;
  ++rx_.next_index;
  if (rx_.next_index == frames_for(rx_.length)) finish_segment();
}

void Bootloader::finish_segment() {
  rx_.active = false;
  if (crc32_ieee(segment_, rx_.length) != rx_.crc32) {
    reply_segment(BootStatus::kCrcMismatch, rx_.offset);
    return;
  }
  // The last segment is padded to a whole word with erased bytes.
  const uint32_t n = round_up(rx_.length, kFlashWordBytes);
  for (uint32_t i = rx_.length; i < n; ++i) segment_[i] = 0xFFu;
  const uint32_t index = rx_.offset / kSegmentBytes;
  if (!program_checked(flash_, flash_.layout().staging.offset + rx_.offset, segment_, n) ||
      !journal_.mark_segment(index)) {
    clear_staging();
    reply_segment(BootStatus::kFlashError, 0u);
    return;
  }
  staged_verified_ = false;
  staged_bytes_ = prefix_bytes(index + 1u, staging_.image_bytes);
  reply_segment(BootStatus::kOk, staged_bytes_);
}

// ---- verify, install, start

void Bootloader::handle_verify() {
  if (!staging_valid_ || staged_bytes_ != staging_.image_bytes) {
    // After a refusal staging is cleared: a retry whose answer was lost
    // hears the refusal again.
    reply_status(Opcode::kVerify, verify_refusal_ != BootStatus::kOk ? verify_refusal_ : BootStatus::kNotComplete);
    return;
  }
  const ImageExpect expect{staging_.target, config_.hardware_id, config_.public_key, staging_.image_bytes};
  const BootStatus s = check_image(flash_, flash_.layout().staging, expect);
  if (s == BootStatus::kOk) {
    staged_verified_ = true;
  } else {
    clear_staging();
    verify_refusal_ = s;
  }
  reply_status(Opcode::kVerify, s);
}

void Bootloader::handle_install() {
  if (installed_ && !staging_valid_) {
    reply_status(Opcode::kInstall, BootStatus::kOk);  // a retry whose first answer was lost
    return;
  }
  if (!staging_valid_ || !staged_verified_) {
    reply_status(Opcode::kInstall, BootStatus::kNotComplete);
    return;
  }
  reply_status(Opcode::kInstall, install_staged());
}

void Bootloader::handle_start() {
  app_valid_ = check_slot(ImageTarget::kApplication, &app_header_) == BootStatus::kOk;
  if (!app_valid_) {
    reply_status(Opcode::kStart, BootStatus::kNoValidImage);
    return;
  }
  reply_status(Opcode::kStart, BootStatus::kOk);
  start_requested_ = true;
}

}  // namespace magstride::boot
