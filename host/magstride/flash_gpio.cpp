#include "host/magstride/flash_gpio.h"

#include <gpiod.h>
#include <time.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace magstride::flash {
namespace {

constexpr const char* kConsumer = "magstride-flash";

void sleep_ms(int ms) {
  timespec ts{ms / 1000, (ms % 1000) * 1000000L};
  while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
  }
}

bool parse_offset(const std::string& s, unsigned* out) {
  if (s.empty() || s.find_first_not_of("0123456789") != std::string::npos || s.size() > 6) return false;
  *out = static_cast<unsigned>(std::strtoul(s.c_str(), nullptr, 10));
  return true;
}

}  // namespace

BootLines::~BootLines() {
  if (reset_) gpiod_line_release(reset_);
  if (boot_) gpiod_line_release(boot_);
  if (chip_) gpiod_chip_close(chip_);
}

bool BootLines::find(const std::string& spec, const char* what, gpiod_line** out, std::string* error) {
  // A name first: a line may be called "3" too, but names are what a board's
  // device tree gives, and an offset is the fallback.
  gpiod_line* line = gpiod_chip_find_line(chip_, spec.c_str());
  unsigned offset = 0;
  if (!line && parse_offset(spec, &offset)) {
    if (offset >= gpiod_chip_num_lines(chip_)) {
      *error = std::string("--") + what + " " + spec + ": " + chip_name_ + " has lines 0.." +
               std::to_string(gpiod_chip_num_lines(chip_) - 1);
      return false;
    }
    line = gpiod_chip_get_line(chip_, offset);
  }
  if (!line) {
    *error = std::string("--") + what + " " + spec + ": no line of that name (nor offset) on " + chip_name_ +
             " (gpioinfo " + chip_name_ + " lists them)";
    return false;
  }
  *out = line;
  return true;
}

bool BootLines::open(const std::string& chip, const std::string& reset, const std::string& boot, bool active_low,
                     std::string* error) {
  chip_ = gpiod_chip_open_lookup(chip.c_str());
  if (!chip_) {
    *error = "--gpiochip " + chip + ": " + std::strerror(errno) + " (gpiodetect lists the chips)";
    return false;
  }
  chip_name_ = gpiod_chip_name(chip_);
  gpiod_line *r = nullptr, *b = nullptr;
  if (!find(reset, "reset", &r, error) || !find(boot, "boot", &b, error)) return false;
  if (r == b) {
    *error = "--reset and --boot name the same line (" + chip_name_ + " line " + std::to_string(gpiod_line_offset(r)) +
             ")";
    return false;
  }
  const int flags = active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0;
  for (auto [line, what] : {std::pair<gpiod_line*, const char*>{r, "RESET"}, {b, "BOOT"}}) {
    if (gpiod_line_request_output_flags(line, kConsumer, flags, 0) != 0) {
      *error = std::string(what) + " (" + chip_name_ + " line " + std::to_string(gpiod_line_offset(line)) +
               "): cannot request it as an output: " + std::strerror(errno) +
               (gpiod_line_is_used(line) ? " (in use by another program)" : "");
      return false;
    }
    (line == r ? reset_ : boot_) = line;
  }
  description_ = chip_name_ + " RESET line " + std::to_string(gpiod_line_offset(r)) + ", BOOT line " +
                 std::to_string(gpiod_line_offset(b)) + (active_low ? " (active low)" : " (active high)");
  return true;
}

bool BootLines::set(gpiod_line* line, int value, const char* what, std::string* error) {
  if (gpiod_line_set_value(line, value) == 0) return true;
  *error = std::string("cannot set ") + what + " on " + chip_name_ + ": " + std::strerror(errno);
  return false;
}

bool BootLines::pulse_reset(std::string* error) {
  if (!set(reset_, 1, "RESET", error)) return false;
  sleep_ms(kResetPulseMs);
  return set(reset_, 0, "RESET", error);
}

bool BootLines::enter_bootloader(std::string* error) {
  if (!set(boot_, 1, "BOOT", error)) return false;
  sleep_ms(kBootSetupMs);
  return pulse_reset(error);
}

bool BootLines::start_application(std::string* error) {
  if (!set(boot_, 0, "BOOT", error)) return false;
  sleep_ms(kBootSetupMs);
  return pulse_reset(error);
}

}  // namespace magstride::flash
