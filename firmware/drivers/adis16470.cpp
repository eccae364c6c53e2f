#include "firmware/drivers/adis16470.h"

namespace magstride {

namespace {
constexpr float kG = 9.80665f;
constexpr float kDegToRad = 0.017453292519943295f;
}  // namespace

const char* sensor_status_text(SensorStatus s) {
  switch (s) {
    case SensorStatus::kOk: return "ok";
    case SensorStatus::kBusError: return "SPI bus error";
    case SensorStatus::kWrongId: return "wrong identity";
    case SensorStatus::kNoData: return "no new data";
    case SensorStatus::kChecksum: return "checksum mismatch";
    case SensorStatus::kDeviceError: return "device reports an error";
    case SensorStatus::kStale: return "sample counter did not advance";
  }
  return "unknown";
}

SensorStatus Adis16470::word(uint16_t tx, uint16_t& rx) {
  const uint8_t t[2] = {static_cast<uint8_t>(tx >> 8), static_cast<uint8_t>(tx & 0xFFu)};
  uint8_t r[2] = {0, 0};
  if (dev_.transfer(t, r, 2) != SpiStatus::kOk) return SensorStatus::kBusError;
  rx = static_cast<uint16_t>((r[0] << 8) | r[1]);
  return SensorStatus::kOk;
}

SensorStatus Adis16470::read_register(uint8_t addr, uint16_t& value) {
  uint16_t dummy = 0;
  // The answer to a read arrives with the next word.
  SensorStatus s = word(static_cast<uint16_t>((addr & 0x7Fu) << 8), dummy);
  if (s != SensorStatus::kOk) return s;
  return word(0x0000, value);
}

SensorStatus Adis16470::write_register(uint8_t addr, uint16_t value) {
  uint16_t dummy = 0;
  SensorStatus s = word(static_cast<uint16_t>(0x8000u | ((addr & 0x7Fu) << 8) | (value & 0xFFu)), dummy);
  if (s != SensorStatus::kOk) return s;
  return word(static_cast<uint16_t>(0x8000u | (((addr + 1u) & 0x7Fu) << 8) | (value >> 8)), dummy);
}

SensorStatus Adis16470::init(uint16_t dec_rate) {
  uint16_t id = 0;
  SensorStatus s = read_register(kRegProdId, id);
  if (s != SensorStatus::kOk) return s;
  if (id != kProdId) return SensorStatus::kWrongId;
  s = write_register(kRegDecRate, dec_rate);
  if (s != SensorStatus::kOk) return s;
  uint16_t back = 0;
  s = read_register(kRegDecRate, back);
  if (s != SensorStatus::kOk) return s;
  if (back != dec_rate) return SensorStatus::kDeviceError;
  have_counter_ = false;
  return SensorStatus::kOk;
}

SensorStatus Adis16470::read(ImuReading& out) {
  uint8_t tx[22] = {static_cast<uint8_t>(kBurstCommand >> 8), static_cast<uint8_t>(kBurstCommand & 0xFFu)};
  uint8_t rx[22] = {};
  if (dev_.transfer(tx, rx, sizeof tx) != SpiStatus::kOk) return SensorStatus::kBusError;
  uint16_t w[10];
  uint16_t sum = 0;
  for (int i = 0; i < 10; ++i) {
    const uint8_t hi = rx[2 + 2 * i], lo = rx[3 + 2 * i];
    w[i] = static_cast<uint16_t>((hi << 8) | lo);
    if (i < 9) sum = static_cast<uint16_t>(sum + hi + lo);
  }
  if (sum != w[9]) return SensorStatus::kChecksum;
  ImuReading r;
  r.diag_stat = w[0];
  for (int i = 0; i < 3; ++i) {
    r.gyro_radps[i] = static_cast<float>(static_cast<int16_t>(w[1 + i])) * (kGyroLsbDps * kDegToRad);
    r.accel_mps2[i] = static_cast<float>(static_cast<int16_t>(w[4 + i])) * (kAccelLsbG * kG);
  }
  r.temp_c = static_cast<float>(static_cast<int16_t>(w[7])) * kTempLsbC;
  r.data_counter = w[8];
  if ((r.diag_stat & kDiagErrors) != 0) return SensorStatus::kDeviceError;
  const bool stale = have_counter_ && r.data_counter == last_counter_;
  have_counter_ = true;
  last_counter_ = r.data_counter;
  if (stale) return SensorStatus::kStale;
  out = r;
  return SensorStatus::kOk;
}

}  // namespace magstride
