// One SPI device on a bus: a full-duplex transfer with the device's chip
// select held for the whole transfer. The Cortex-M7 port implements it on the
// SPI peripheral; host tests on a register-level emulator (drivers/emul/).
#pragma once

#include <cstddef>
#include <cstdint>

namespace magstride {

enum class SpiStatus : uint8_t { kOk = 0, kTimeout, kBusError };

class SpiDevice {
 public:
  virtual SpiStatus transfer(const uint8_t* tx, uint8_t* rx, size_t n) = 0;

 protected:
  ~SpiDevice() = default;
};

enum class SensorStatus : uint8_t {
  kOk = 0,
  kBusError,     // the SPI transfer itself failed
  kWrongId,      // identity register: not the part we drive
  kNoData,       // data-ready not set: nothing new
  kChecksum,     // burst checksum mismatch
  kDeviceError,  // the part reports an internal error
  kStale,        // the part's sample counter did not advance
};

const char* sensor_status_text(SensorStatus s);

}  // namespace magstride
