// The boot's RESET and BOOT-select lines through libgpiod (Debian's 1.6: the
// v1 API). "Asserted" is the active level: high, or low with --active-low
// (GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW, so the kernel inverts for us).
//
//   enter_bootloader: BOOT asserted and held (kBootSetupMs before RESET),
//                     RESET asserted kResetPulseMs
//                     then released: the MCU starts into its bootloader,
//                     which sees BOOT and waits for the host.
//   start_application: BOOT released, RESET pulsed: the bootloader checks
//                     the application and jumps.
//
// The lines stay requested (and so at their last value) until the object is
// destroyed.
#pragma once

#include <string>

struct gpiod_chip;
struct gpiod_line;

namespace magstride::flash {

constexpr int kResetPulseMs = 50;
// BOOT settles this long before RESET asserts: a board's filter on the pin
// (and a sampled input) sees the new level when reset is released.
constexpr int kBootSetupMs = 10;

class BootLines {
 public:
  BootLines() = default;
  ~BootLines();
  BootLines(const BootLines&) = delete;
  BootLines& operator=(const BootLines&) = delete;

  // chip: a name, number, path or label (gpiod_chip_open_lookup); each line
  // by its name (gpiod_chip_find_line), else an offset on chip. Requests
  // both as outputs, released (RESET first, then BOOT).
  bool open(const std::string& chip, const std::string& reset, const std::string& boot, bool active_low,
            std::string* error);
  bool enter_bootloader(std::string* error);
  bool start_application(std::string* error);
  // What open() found, for messages: "gpiochip0 line 3 'RESET'".
  const std::string& description() const { return description_; }

 private:
  bool find(const std::string& spec, const char* what, gpiod_line** out, std::string* error);
  bool set(gpiod_line* line, int value, const char* what, std::string* error);
  bool pulse_reset(std::string* error);

  gpiod_chip* chip_ = nullptr;
  gpiod_line *reset_ = nullptr, *boot_ = nullptr;
  std::string chip_name_, description_;
};

}  // namespace magstride::flash
