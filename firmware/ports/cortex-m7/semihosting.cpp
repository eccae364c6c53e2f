#include "firmware/ports/cortex-m7/semihosting.h"

namespace magstride::semihost {

namespace {

enum : uint32_t {
  kSysOpen = 0x01, kSysClose = 0x02, kSysWrite0 = 0x04, kSysWrite = 0x05, kSysRead = 0x06,
  kSysGetCmdline = 0x15, kSysExit = 0x18, kSysExitExtended = 0x20,
};
constexpr uint32_t kAdpStoppedApplicationExit = 0x20026;

uint32_t call(uint32_t op, const void* arg) {
  register uint32_t r0 __asm__("r0") = op;
  register const void* r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

size_t length(const char* s) {
  size_t n = 0;
  while (s[n] != '\0') ++n;
  return n;
}

}  // namespace

int open(const char* path, int mode) {
  const uint32_t args[3] = {reinterpret_cast<uint32_t>(path), static_cast<uint32_t>(mode), length(path)};
  return static_cast<int>(call(kSysOpen, args));
}

int close(int fd) {
  const uint32_t args[1] = {static_cast<uint32_t>(fd)};
  return static_cast<int>(call(kSysClose, args));
}

size_t write(int fd, const void* buf, size_t n) {
  const uint32_t args[3] = {static_cast<uint32_t>(fd), reinterpret_cast<uint32_t>(buf), n};
  return n - call(kSysWrite, args);
}

size_t read(int fd, void* buf, size_t n) {
  const uint32_t args[3] = {static_cast<uint32_t>(fd), reinterpret_cast<uint32_t>(buf), n};
  return n - call(kSysRead, args);
}

void write0(const char* text) { call(kSysWrite0, text); }

bool cmdline(char* buf, size_t cap) {
  uint32_t args[2] = {reinterpret_cast<uint32_t>(buf), cap};
  return call(kSysGetCmdline, args) == 0;
}

void exit(int code) {
  const uint32_t args[2] = {kAdpStoppedApplicationExit, static_cast<uint32_t>(code)};
  call(kSysExitExtended, args);
  // A host without the extended call: the plain one (status 0 or 1).
  call(kSysExit, reinterpret_cast<const void*>(code == 0 ? kAdpStoppedApplicationExit : 0x20023u));
  for (;;) {
  }
}

}  // namespace magstride::semihost
