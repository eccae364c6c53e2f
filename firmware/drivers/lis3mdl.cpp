#include "firmware/drivers/lis3mdl.h"

namespace magstride {

SensorStatus Lis3mdl::read_registers(uint8_t addr, uint8_t* data, uint8_t n) {
  uint8_t tx[8] = {static_cast<uint8_t>(0x80u | 0x40u | (addr & 0x3Fu))};
  uint8_t rx[8] = {};
  if (n > 7) return SensorStatus::kBusError;
  if (dev_.transfer(tx, rx, static_cast<size_t>(n) + 1u) != SpiStatus::kOk) return SensorStatus::kBusError;
  for (uint8_t i = 0; i < n; ++i) data[i] = rx[1 + i];
  return SensorStatus::kOk;
}

SensorStatus Lis3mdl::write_register(uint8_t addr, uint8_t value) {
  const uint8_t tx[2] = {static_cast<uint8_t>(addr & 0x3Fu), value};
  uint8_t rx[2];
  return dev_.transfer(tx, rx, 2) == SpiStatus::kOk ? SensorStatus::kOk : SensorStatus::kBusError;
}

SensorStatus Lis3mdl::init() {
  uint8_t id = 0;
  SensorStatus s = read_registers(kRegWhoAmI, &id, 1);
  if (s != SensorStatus::kOk) return s;
  if (id != kWhoAmI) return SensorStatus::kWrongId;
  const uint8_t cfg[4][2] = {{kRegCtrl1, kCtrl1UhpFastOdr}, {kRegCtrl2, kCtrl2Fs16}, {kRegCtrl3, kCtrl3Continuous},
                             {kRegCtrl4, kCtrl4UhpZ}};
  for (const auto& c : cfg) {
    s = write_register(c[0], c[1]);
    if (s != SensorStatus::kOk) return s;
    uint8_t back = 0;
    s = read_registers(c[0], &back, 1);
    if (s != SensorStatus::kOk) return s;
    if (back != c[1]) return SensorStatus::kDeviceError;
  }
  return SensorStatus::kOk;
}

SensorStatus Lis3mdl::read(float field_uT[3], bool* saturated) {
  uint8_t st = 0;
  SensorStatus s = read_registers(kRegStatus, &st, 1);
  if (s != SensorStatus::kOk) return s;
  if ((st & 0x08u) == 0) return SensorStatus::kNoData;  // ZYXDA
  uint8_t d[6];
  s = read_registers(kRegOutXL, d, 6);
  if (s != SensorStatus::kOk) return s;
  bool sat = false;
  for (int i = 0; i < 3; ++i) {
    const int16_t raw = static_cast<int16_t>(d[2 * i] | (d[2 * i + 1] << 8));
    sat = sat || raw >= kFullScaleLsb || raw <= -kFullScaleLsb;
    field_uT[i] = static_cast<float>(raw) * kUtPerLsb;
  }
  if (saturated) *saturated = sat;
  return SensorStatus::kOk;
}

}  // namespace magstride
