// Register-level emulator of the LIS3MDL on the SPI bus, for host tests.
#pragma once

#include <cstdint>

#include "firmware/drivers/lis3mdl.h"

namespace magstride::emul {

class Lis3mdlEmul : public SpiDevice {
 public:
  Lis3mdlEmul();
  SpiStatus transfer(const uint8_t* tx, uint8_t* rx, size_t n) override;
  // A new sample in uT (clipped at full scale, as the part does); ZYXDA set.
  void set_field(const float field_uT[3]);
  void fail_next_transfers(int n) { fail_next_ = n; }
  void set_who_am_i(uint8_t v) { regs_[Lis3mdl::kRegWhoAmI] = v; }
  uint8_t reg(uint8_t a) const { return regs_[a & 0x3Fu]; }

 private:
  uint8_t regs_[64] = {};
  int fail_next_ = 0;
};

}  // namespace magstride::emul
