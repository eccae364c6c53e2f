// A NOR flash in memory, for the bootloader's tests and tools/flash-faults
// (host only: it allocates). It keeps the BootFlash rules strictly: erase
// sets a page to 0xFF, program only clears bits (stored = old & new) and
// refuses unaligned offsets and lengths, anything out of range fails.
//
// A power cut: arm_cut(n) makes the n-th operation from then on (0-based,
// reads included) the last one. A program cut writes a random number of its
// words whole, then one word with a random part of the bits it clears; an
// erase cut sets a random prefix of the page to 0xFF, then one word with a
// random part of its bits set; a read cut returns nothing. That operation and
// every later one fail (dead() is true) until revive(), which is the next
// power-up: the bytes stay as the cut left them.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "firmware/bootloader/boot_port.h"

namespace magstride::boot {

enum class FlashOp : uint8_t { kRead, kErase, kProgram };

struct FlashOpRecord {
  FlashOp op;
  uint32_t offset, bytes;
  int phase;  // what the caller set with set_phase() when it happened
};

class SimFlash final : public BootFlash {
 public:
  explicit SimFlash(const FlashLayout& layout);

  const FlashLayout& layout() const override { return layout_; }
  bool read(uint32_t offset, uint8_t* out, uint32_t n) override;
  bool erase_page(uint32_t offset) override;
  bool program(uint32_t offset, const uint8_t* in, uint32_t n) override;

  std::vector<uint8_t>& bytes() { return bytes_; }
  const std::vector<uint8_t>& bytes() const { return bytes_; }

  void arm_cut(uint64_t after_ops, uint64_t seed);
  void disarm() { cut_armed_ = false; }
  bool dead() const { return dead_; }
  void revive() { dead_ = false; }  // power back: a cut armed for later stays armed

  // Operations since construction (or clear_log), and optionally their list.
  uint64_t ops() const { return ops_; }
  void set_logging(bool on) { logging_ = on; }
  void set_phase(int phase) { phase_ = phase; }
  const std::vector<FlashOpRecord>& log() const { return log_; }
  void clear_log() { log_.clear(); ops_ = 0; }

 private:
  // Counts the operation; true when it is the one to cut (dead_ set).
  bool count(FlashOp op, uint32_t offset, uint32_t n);
  bool in_range(uint32_t offset, uint32_t n) const { return offset <= bytes_.size() && n <= bytes_.size() - offset; }
  void cut_program(uint32_t offset, const uint8_t* in, uint32_t n);
  void cut_erase(uint32_t offset);

  FlashLayout layout_;
  std::vector<uint8_t> bytes_;
  uint64_t ops_ = 0, cut_at_ = 0;
  bool cut_armed_ = false, dead_ = false, logging_ = false;
  int phase_ = 0;
  std::vector<FlashOpRecord> log_;
  std::mt19937_64 rng_;
};

}  // namespace magstride::boot
