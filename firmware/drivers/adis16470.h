// Analog Devices ADIS16470 IMU over SPI (data sheet Rev. C): 16-bit words,
// mode 3, read = one word with the register address (bit 15 clear), data in
// the next word; write = bit 15 set, one byte per word. Burst read: the word
// 0x6800, then DIAG_STAT, gyro x/y/z, accel x/y/z, TEMP_OUT, DATA_CNTR and a
// checksum (the byte sum of the nine words before it).
#pragma once

#include <cstdint>

#include "firmware/drivers/spi_bus.h"

namespace magstride {

struct ImuReading {
  float accel_mps2[3] = {0, 0, 0};
  float gyro_radps[3] = {0, 0, 0};
  float temp_c = 0;
  uint16_t data_counter = 0;
  uint16_t diag_stat = 0;
};

class Adis16470 {
 public:
  static constexpr uint8_t kRegDiagStat = 0x02, kRegDataCntr = 0x22, kRegMscCtrl = 0x60, kRegDecRate = 0x64,
                           kRegGlobCmd = 0x68, kRegProdId = 0x72;
  static constexpr uint16_t kProdId = 0x4056;  // 16470
  static constexpr uint16_t kBurstCommand = 0x6800;
  static constexpr float kGyroLsbDps = 0.1f;       // 16-bit burst: 10 LSB per deg/s
  static constexpr float kAccelLsbG = 0.00125f;    // 16-bit burst: 800 LSB per g
  static constexpr float kTempLsbC = 0.1f;
  // DIAG_STAT bits that mean the sample cannot be trusted.
  static constexpr uint16_t kDiagErrors = 0x00EEu;  // overrun, flash, SPI, sensor, memory, clock

  explicit Adis16470(SpiDevice& dev) : dev_(dev) {}

  // Identity check and output rate: 2000 Hz internal / (dec_rate + 1).
  SensorStatus init(uint16_t dec_rate);
  // One burst. kStale when DATA_CNTR did not move since the last read.
  SensorStatus read(ImuReading& out);

  SensorStatus read_register(uint8_t addr, uint16_t& value);
  SensorStatus write_register(uint8_t addr, uint16_t value);

 private:
  SensorStatus word(uint16_t tx, uint16_t& rx);
  SpiDevice& dev_;
  bool have_counter_ = false;
  uint16_t last_counter_ = 0;
};

}  // namespace magstride
