// Register-level emulator of the ADIS16470 on the SPI bus, for host tests
// (the model: Zephyr's emul_* sensor bus emulators). Fed samples from the
// simulator's streams; faults injected on demand.
#pragma once

#include <cstdint>

#include "firmware/drivers/adis16470.h"

namespace magstride::emul {

class Adis16470Emul : public SpiDevice {
 public:
  SpiStatus transfer(const uint8_t* tx, uint8_t* rx, size_t n) override;

  // A new output sample (SI units); DATA_CNTR advances unless stuck.
  void set_sample(const float accel_mps2[3], const float gyro_radps[3], float temp_c = 25.f);

  // Faults.
  void fail_next_transfers(int n) { fail_next_ = n; }
  void set_link(bool up) { link_up_ = up; }       // the remote boot's cable
  void set_stuck(bool stuck) { stuck_ = stuck; }  // outputs and counter frozen
  void set_prod_id(uint16_t id) { regs_[Adis16470::kRegProdId / 2] = id; }
  void set_diag_stat(uint16_t v) { regs_[Adis16470::kRegDiagStat / 2] = v; }
  void corrupt_next_checksum() { corrupt_ = true; }

  uint16_t reg(uint8_t addr) const { return regs_[(addr & 0x7Fu) / 2]; }
  uint32_t transfers() const { return transfers_; }

 private:
  uint16_t regs_[64] = {};
  int16_t out_[7] = {};  // gyro x,y,z, accel x,y,z, temp
  uint16_t pending_read_ = 0xFFFF;
  int fail_next_ = 0;
  bool link_up_ = true, stuck_ = false, corrupt_ = false, initialised_ = false;
  uint32_t transfers_ = 0;
};

}  // namespace magstride::emul
