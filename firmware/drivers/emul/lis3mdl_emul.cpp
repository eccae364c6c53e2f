#include "firmware/drivers/emul/lis3mdl_emul.h"

#include <cmath>

namespace magstride::emul {

Lis3mdlEmul::Lis3mdlEmul() {
  regs_[Lis3mdl::kRegWhoAmI] = Lis3mdl::kWhoAmI;
  regs_[Lis3mdl::kRegCtrl3] = 0x03;  // power-down after reset
}

void Lis3mdlEmul::set_field(const float field_uT[3]) {
  for (int i = 0; i < 3; ++i) {
    long raw = std::lround(field_uT[i] / Lis3mdl::kUtPerLsb);
    if (raw > Lis3mdl::kFullScaleLsb) raw = Lis3mdl::kFullScaleLsb;
    if (raw < -Lis3mdl::kFullScaleLsb) raw = -Lis3mdl::kFullScaleLsb;
    const uint16_t u = static_cast<uint16_t>(static_cast<int16_t>(raw));
    regs_[Lis3mdl::kRegOutXL + 2 * i] = static_cast<uint8_t>(u & 0xFFu);
    regs_[Lis3mdl::kRegOutXL + 2 * i + 1] = static_cast<uint8_t>(u >> 8);
  }
  if (regs_[Lis3mdl::kRegStatus] & 0x08u) regs_[Lis3mdl::kRegStatus] |= 0x80u;  // overrun: unread sample replaced
  regs_[Lis3mdl::kRegStatus] |= 0x08u;
}

SpiStatus Lis3mdlEmul::transfer(const uint8_t* tx, uint8_t* rx, size_t n) {
  if (fail_next_ > 0) {
    --fail_next_;
    return SpiStatus::kBusError;
  }
  if (n == 0) return SpiStatus::kOk;
  const bool read = (tx[0] & 0x80u) != 0, inc = (tx[0] & 0x40u) != 0;
  uint8_t a = tx[0] & 0x3Fu;
  rx[0] = 0;
  for (size_t i = 1; i < n; ++i) {
    if (read) {
      rx[i] = regs_[a];
      if (a == Lis3mdl::kRegOutXL + 5) regs_[Lis3mdl::kRegStatus] = 0;  // OUT_Z_H read: sample consumed
    } else {
      rx[i] = 0;
      if (a != Lis3mdl::kRegWhoAmI && a != Lis3mdl::kRegStatus && a < Lis3mdl::kRegOutXL) regs_[a] = tx[i];
    }
    if (inc) a = static_cast<uint8_t>((a + 1u) & 0x3Fu);
  }
  return SpiStatus::kOk;
}

}  // namespace magstride::emul
