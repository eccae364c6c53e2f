#include "firmware/bootloader/sim_flash.h"

#include <algorithm>

namespace magstride::boot {

SimFlash::SimFlash(const FlashLayout& layout) : layout_(layout), bytes_(layout.total_bytes(), 0xFFu) {}

void SimFlash::arm_cut(uint64_t after_ops, uint64_t seed) {
  cut_armed_ = true;
  cut_at_ = ops_ + after_ops;
  rng_.seed(seed);
}

bool SimFlash::count(FlashOp op, uint32_t offset, uint32_t n) {
  if (logging_) log_.push_back(FlashOpRecord{op, offset, n, phase_});
  const bool cut = cut_armed_ && ops_ == cut_at_;
  ++ops_;
  if (cut) {
    dead_ = true;
    cut_armed_ = false;
  }
  return cut;
}

bool SimFlash::read(uint32_t offset, uint8_t* out, uint32_t n) {
  if (dead_ || count(FlashOp::kRead, offset, n) || !in_range(offset, n)) return false;
  std::copy(bytes_.begin() + offset, bytes_.begin() + offset + n, out);
  return true;
}

bool SimFlash::erase_page(uint32_t offset) {
  if (dead_) return false;
  if (offset % layout_.page_bytes != 0 || !in_range(offset, layout_.page_bytes)) {
    count(FlashOp::kErase, offset, layout_.page_bytes);
    return false;
  }
  if (count(FlashOp::kErase, offset, layout_.page_bytes)) {
    cut_erase(offset);
    return false;
  }
  std::fill(bytes_.begin() + offset, bytes_.begin() + offset + layout_.page_bytes, 0xFFu);
  return true;
}

bool SimFlash::program(uint32_t offset, const uint8_t* in, uint32_t n) {
  if (dead_) return false;
  const bool aligned = offset % kFlashWordBytes == 0 && n % kFlashWordBytes == 0;
  if (count(FlashOp::kProgram, offset, n)) {
    if (aligned && in_range(offset, n)) cut_program(offset, in, n);
    return false;
  }
  if (!aligned || !in_range(offset, n)) return false;
  for (uint32_t i = 0; i < n; ++i) bytes_[offset + i] &= in[i];
  return true;
}

// Whole words first, then one word with a random part of its cleared bits.
void SimFlash::cut_program(uint32_t offset, const uint8_t* in, uint32_t n) {
  const uint32_t words = n / kFlashWordBytes;
  const uint32_t whole = static_cast<uint32_t>(rng_() % words);
  for (uint32_t i = 0; i < whole * kFlashWordBytes; ++i) bytes_[offset + i] &= in[i];
  for (uint32_t i = whole * kFlashWordBytes; i < (whole + 1) * kFlashWordBytes; ++i) {
    const uint8_t clears = static_cast<uint8_t>(~in[i]);
    const uint8_t done = static_cast<uint8_t>(clears & static_cast<uint8_t>(rng_()));
    bytes_[offset + i] = static_cast<uint8_t>(bytes_[offset + i] & ~done);
  }
}

// A prefix of the page erased, then one word with a random part of its bits set.
void SimFlash::cut_erase(uint32_t offset) {
  const uint32_t words = layout_.page_bytes / kFlashWordBytes;
  const uint32_t whole = static_cast<uint32_t>(rng_() % words);
  std::fill(bytes_.begin() + offset, bytes_.begin() + offset + whole * kFlashWordBytes, 0xFFu);
  for (uint32_t i = whole * kFlashWordBytes; i < (whole + 1) * kFlashWordBytes; ++i) {
    bytes_[offset + i] = static_cast<uint8_t>(bytes_[offset + i] | static_cast<uint8_t>(rng_()));
  }
}

}  // namespace magstride::boot
