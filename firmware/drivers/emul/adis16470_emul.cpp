#include "firmware/drivers/emul/adis16470_emul.h"

#include <cmath>

namespace magstride::emul {

namespace {
int16_t clamp16(float v) {
  const long r = std::lround(v);
  return static_cast<int16_t>(r > 32767 ? 32767 : (r < -32768 ? -32768 : r));
}
}  // namespace

void Adis16470Emul::set_sample(const float accel_mps2[3], const float gyro_radps[3], float temp_c) {
  if (!initialised_) {
    regs_[Adis16470::kRegProdId / 2] = regs_[Adis16470::kRegProdId / 2] ? regs_[Adis16470::kRegProdId / 2] : Adis16470::kProdId;
    initialised_ = true;
  }
  if (stuck_) return;
  for (int i = 0; i < 3; ++i) {
    out_[i] = clamp16(gyro_radps[i] / (Adis16470::kGyroLsbDps * 0.017453292519943295f));
    out_[3 + i] = clamp16(accel_mps2[i] / (Adis16470::kAccelLsbG * 9.80665f));
  }
  out_[6] = clamp16(temp_c / Adis16470::kTempLsbC);
  regs_[Adis16470::kRegDataCntr / 2] = static_cast<uint16_t>(regs_[Adis16470::kRegDataCntr / 2] + 1u);
}

SpiStatus Adis16470Emul::transfer(const uint8_t* tx, uint8_t* rx, size_t n) {
  ++transfers_;
  if (!initialised_) {
    if (regs_[Adis16470::kRegProdId / 2] == 0) regs_[Adis16470::kRegProdId / 2] = Adis16470::kProdId;
    initialised_ = true;
  }
  if (!link_up_) return SpiStatus::kTimeout;
  if (fail_next_ > 0) {
    --fail_next_;
    return SpiStatus::kBusError;
  }
  for (size_t i = 0; i < n; ++i) rx[i] = 0;
  if (n == 22 && tx[0] == 0x68 && tx[1] == 0x00) {  // burst
    uint16_t w[10];
    w[0] = regs_[Adis16470::kRegDiagStat / 2];
    for (int i = 0; i < 7; ++i) w[1 + i] = static_cast<uint16_t>(out_[i]);
    w[8] = regs_[Adis16470::kRegDataCntr / 2];
    uint16_t sum = 0;
    for (int i = 0; i < 9; ++i) sum = static_cast<uint16_t>(sum + (w[i] >> 8) + (w[i] & 0xFFu));
    w[9] = corrupt_ ? static_cast<uint16_t>(sum ^ 0x0100u) : sum;
    corrupt_ = false;
    for (int i = 0; i < 10; ++i) {
      rx[2 + 2 * i] = static_cast<uint8_t>(w[i] >> 8);
      rx[3 + 2 * i] = static_cast<uint8_t>(w[i] & 0xFFu);
    }
    pending_read_ = 0xFFFF;
    return SpiStatus::kOk;
  }
  for (size_t k = 0; k + 2 <= n; k += 2) {  // 16-bit words
    const uint16_t word = static_cast<uint16_t>((tx[k] << 8) | tx[k + 1]);
    uint16_t out = 0;
    if (pending_read_ != 0xFFFF) out = regs_[pending_read_ / 2];
    pending_read_ = 0xFFFF;
    if (word & 0x8000u) {  // write one byte
      const uint8_t addr = static_cast<uint8_t>((word >> 8) & 0x7Fu);
      uint16_t& r = regs_[addr / 2];
      if (addr != Adis16470::kRegProdId && addr != Adis16470::kRegProdId + 1)
        r = (addr & 1u) ? static_cast<uint16_t>((r & 0x00FFu) | ((word & 0xFFu) << 8))
                        : static_cast<uint16_t>((r & 0xFF00u) | (word & 0xFFu));
    } else {
      pending_read_ = static_cast<uint16_t>((word >> 8) & 0x7Eu);
    }
    rx[k] = static_cast<uint8_t>(out >> 8);
    rx[k + 1] = static_cast<uint8_t>(out & 0xFFu);
  }
  return SpiStatus::kOk;
}

}  // namespace magstride::emul
