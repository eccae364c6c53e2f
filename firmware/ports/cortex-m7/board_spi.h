// The boot's SPI: an SpiDevice on an ARM PrimeCell PL022 SSP controller (the
// mps2's, whose memory map this port is written for), its chip select a pin
// of the CMSDK GPIO held low for the whole transfer (the ADIS16470's burst
// read is one transfer). SPI mode 3, 8-bit frames, 0.96 MHz from the 25 MHz
// peripheral clock: below the ADIS16470's 1 MHz burst limit and the
// LIS3MDL's 10 MHz. Every wait is bounded: a part that does not answer costs
// a kTimeout, not a hung cycle.
#pragma once

#include <cstddef>
#include <cstdint>

#include "firmware/drivers/spi_bus.h"

namespace magstride::m7 {

class Pl022Spi : public SpiDevice {
 public:
  Pl022Spi(uintptr_t ssp_base, uint32_t cs_pin) : base_(ssp_base), cs_mask_(1u << cs_pin) {}
  // Enables the controller and drives the chip select high (idle).
  void init();
  SpiStatus transfer(const uint8_t* tx, uint8_t* rx, size_t n) override;

 private:
  void select(bool on);
  uintptr_t base_;
  uint32_t cs_mask_;
};

}  // namespace magstride::m7
