// What the bootloader's logic needs from its port: a NOR flash laid out as
// flash_map.h says, and a CAN controller that sends. The Cortex-M7 image
// implements them on the SSRAM/flash controller and its CAN peripheral; the
// posix port on a file and a SocketCAN socket; the tests and tools/flash-faults
// on a simulated NOR flash that a power cut can stop at any operation.
//
// NOR semantics (every implementation): erase_page sets a whole page to 0xFF;
// program only clears bits (the stored word becomes old & new), on
// word-aligned offsets and lengths (kFlashWordBytes); read is unrestricted.
// Each call returns false when the operation failed (the device is gone,
// an address is out of range, a controller error): the logic answers
// kFlashError and never assumes a failed write took effect.
#pragma once

#include <cstdint>

#include "common/protocol/can_protocol.h"
#include "firmware/bootloader/flash_map.h"

namespace magstride::boot {

// The programming unit: a 32-bit word (the STM32F7's x32 parallelism; the
// journal's marks are one word each, so a mark is written in one operation).
constexpr uint32_t kFlashWordBytes = 4;

class BootFlash {
 public:
  virtual const FlashLayout& layout() const = 0;
  virtual bool read(uint32_t offset, uint8_t* out, uint32_t n) = 0;
  virtual bool erase_page(uint32_t offset) = 0;  // offset: a multiple of layout().page_bytes
  virtual bool program(uint32_t offset, const uint8_t* in, uint32_t n) = 0;  // word-aligned offset and n

 protected:
  // Not virtual, and protected: ports own their flash statically (a virtual
  // destructor would pull operator delete into the image).
  ~BootFlash() = default;
};

class BootCan {
 public:
  virtual bool send(const CanFrame& f) = 0;

 protected:
  ~BootCan() = default;
};

}  // namespace magstride::boot
