// STMicroelectronics LIS3MDL magnetometer over SPI (data sheet DocID024204
// Rev 6): first byte = address | 0x80 read | 0x40 auto-increment; ultra-high-
// performance on all axes, FAST_ODR (155 Hz), +/-16 gauss, continuous mode.
#pragma once

#include <cstdint>

#include "firmware/drivers/spi_bus.h"

namespace magstride {

class Lis3mdl {
 public:
  static constexpr uint8_t kRegWhoAmI = 0x0F, kRegCtrl1 = 0x20, kRegCtrl2 = 0x21, kRegCtrl3 = 0x22,
                           kRegCtrl4 = 0x23, kRegStatus = 0x27, kRegOutXL = 0x28;
  static constexpr uint8_t kWhoAmI = 0x3D;
  static constexpr uint8_t kCtrl1UhpFastOdr = 0x62;  // OM = UHP, FAST_ODR
  static constexpr uint8_t kCtrl2Fs16 = 0x60;        // +/-16 gauss
  static constexpr uint8_t kCtrl3Continuous = 0x00;
  static constexpr uint8_t kCtrl4UhpZ = 0x0C;
  static constexpr float kUtPerLsb = 100.0f / 1711.0f;  // 1711 LSB/gauss at +/-16 gauss
  static constexpr int kFullScaleLsb = 16 * 1711;       // the output clips here

  explicit Lis3mdl(SpiDevice& dev) : dev_(dev) {}

  SensorStatus init();
  // kNoData when STATUS says no new sample; *saturated when an axis sits at
  // the end of the range (the reading is returned, flagged).
  SensorStatus read(float field_uT[3], bool* saturated);

  SensorStatus read_registers(uint8_t addr, uint8_t* data, uint8_t n);
  SensorStatus write_register(uint8_t addr, uint8_t value);

 private:
  SpiDevice& dev_;
};

}  // namespace magstride
