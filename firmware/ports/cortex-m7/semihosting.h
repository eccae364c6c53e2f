// ARM semihosting (the debugger's, or QEMU's, file and exit services), the
// only I/O of the Cortex-M7 image when it runs in QEMU.
#pragma once

#include <cstddef>
#include <cstdint>

namespace magstride::semihost {

int open(const char* path, int mode);  // mode: 1 "rb", 5 "wb"; -1 on error
int close(int fd);
// Bytes transferred (semihosting returns the count *not* transferred).
size_t write(int fd, const void* buf, size_t n);
size_t read(int fd, void* buf, size_t n);
void write0(const char* text);  // to QEMU's stderr/console
// The command line given to QEMU (-semihosting-config ...,arg=...); false if none.
bool cmdline(char* buf, size_t cap);
[[noreturn]] void exit(int code);  // QEMU exits with this status

}  // namespace magstride::semihost
