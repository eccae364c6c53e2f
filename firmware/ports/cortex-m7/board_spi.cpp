#include "firmware/ports/cortex-m7/board_spi.h"

#include "firmware/ports/cortex-m7/cortex_m7.h"

namespace magstride::m7 {

namespace {

// PL022 registers (ARM DDI 0194), offsets from the controller's base.
constexpr uintptr_t kCr0 = 0x00, kCr1 = 0x04, kDr = 0x08, kSr = 0x0C, kCpsr = 0x10;
constexpr uint32_t kSrTxNotFull = 1u << 1, kSrRxNotEmpty = 1u << 2;
constexpr uint32_t kCr0Mode3Bits8 = (1u << 7) | (1u << 6) | 7u;  // SPH, SPO, DSS = 8 bits
constexpr uint32_t kScr = 12u, kPrescale = 2u;                  // 25 MHz / (2 x 13) = 0.96 MHz
constexpr uint32_t kCr1Enable = 1u << 1;
// CMSDK GPIO 0: the chip selects.
constexpr Reg32 kGpioDataOut{0x40010004u}, kGpioOutEnSet{0x40010010u};
// Polls per byte before the transfer counts as timed out: one byte takes
// ~8.3 us at 0.96 MHz, about 200 polls of the status register.
constexpr int kPollLimit = 2000;

Reg32 reg(uintptr_t base, uintptr_t offset) { return Reg32{base + offset}; }

}  // namespace

void Pl022Spi::init() {
  kGpioOutEnSet.write(cs_mask_);
  select(false);
  reg(base_, kCr1).write(0u);
  reg(base_, kCr0).write(kCr0Mode3Bits8 | (kScr << 8));
  reg(base_, kCpsr).write(kPrescale);
  reg(base_, kCr1).write(kCr1Enable);
}

void Pl022Spi::select(bool on) {
  const uint32_t out = kGpioDataOut.read();
  kGpioDataOut.write(on ? (out & ~cs_mask_) : (out | cs_mask_));  // active low
}

SpiStatus Pl022Spi::transfer(const uint8_t* tx, uint8_t* rx, size_t n) {
  select(true);
  SpiStatus status = SpiStatus::kOk;
  for (size_t i = 0; i < n && status == SpiStatus::kOk; ++i) {
    int polls = 0;
    while (!(reg(base_, kSr).read() & kSrTxNotFull) && polls < kPollLimit) ++polls;
    reg(base_, kDr).write(tx ? tx[i] : 0u);
    while (!(reg(base_, kSr).read() & kSrRxNotEmpty) && polls < kPollLimit) ++polls;
    if (polls >= kPollLimit) {
      status = SpiStatus::kTimeout;
      break;
    }
    const uint8_t b = static_cast<uint8_t>(reg(base_, kDr).read());
    if (rx) rx[i] = b;
  }
  select(false);
  return status;
}

}  // namespace magstride::m7
