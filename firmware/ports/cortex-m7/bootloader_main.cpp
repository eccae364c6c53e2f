// The Cortex-M7 bootloader (magstride-boot-m7) on QEMU's mps2-an500: the
// bootloader's logic (firmware/bootloader/bootloader.h) over the board's
// flash map (flash_map.h's kBoardLayout), which in QEMU is ZBT SSRAM1 at
// address 0: this port keeps NOR rules on it in software (erase a page to
// 0xFF, a program only clears bits, word-aligned), so the logic meets the
// same flash it meets on the board.
//
// At reset: Bootloader::at_reset; a valid application and BOOT not selected
// -> VTOR = the application's vectors (kBoardAppVectorsAddress), MSP = its
// vector 0, branch to its reset vector (the application starts as from a
// reset). Otherwise the bootloader waits for an update over CAN, sending its
// hellos. PORT GAP: QEMU's mps2-an500 has no CAN controller and this port
// has no driver for the board's (STM32F7 bxCAN): the hellos go to a
// BootCan that counts them, no request arrives, and after kQemuWaitMs the
// image reports and exits with kWaitExitCode (on a board it would wait for
// ever). What it decided is reported on the semihosting console.
//
// Semihosting command line (all optional; -semihosting-config ...,arg=WORD):
//   boot-select  the BOOT line asserted at reset (wait even for a valid image)
//   measure      before at_reset, time the primitives alone for the QEMU
//                instruction-count plugin (tools/qemu-plugin/insn_budget.c):
//                SHA-256 of 256 KiB of the application slot between the
//                magstride_boot_mark_sha_* markers, one Ed25519 verify of
//                the slot's header between magstride_boot_mark_sig_*; the
//                whole at_reset is always between magstride_boot_mark_reset_*.
#include <sodium.h>

#include <cstddef>
#include <cstdint>

#include "common/protocol/boot_protocol.h"
#include "common/protocol/firmware_image.h"
#include "firmware/bootloader/signing_public_key.h"
#include "firmware/bootloader/boot_port.h"
#include "firmware/bootloader/bootloader.h"
#include "firmware/bootloader/flash_map.h"
#include "firmware/bootloader/image_check.h"
#include "firmware/ports/cortex-m7/cortex_m7.h"
#include "firmware/ports/cortex-m7/semihosting.h"

using namespace magstride;

extern "C" uint32_t __stack_bottom, __stack_top;

// Instruction-count markers (noinline and non-empty: each keeps its address).
extern "C" __attribute__((noinline)) void magstride_boot_mark_reset_begin() { __asm__ volatile("nop"); }
extern "C" __attribute__((noinline)) void magstride_boot_mark_reset_end() { __asm__ volatile("nop"); }
extern "C" __attribute__((noinline)) void magstride_boot_mark_sha_begin() { __asm__ volatile("nop"); }
extern "C" __attribute__((noinline)) void magstride_boot_mark_sha_end() { __asm__ volatile("nop"); }
extern "C" __attribute__((noinline)) void magstride_boot_mark_sig_begin() { __asm__ volatile("nop"); }
extern "C" __attribute__((noinline)) void magstride_boot_mark_sig_end() { __asm__ volatile("nop"); }

namespace {

// This board's identity: the QEMU application's (qemu_main.cpp: hardware id
// 0x4D530000 + node, node 1).
constexpr int kNode = 1;
constexpr uint32_t kHardwareId = 0x4D530001u;
constexpr uint32_t kSysTickHz = 25000000u;  // mps2's SYSCLK, as cycle_loop.cpp
constexpr uint32_t kQemuWaitMs = 1000;      // 5 hello periods, then report and exit
constexpr int kWaitExitCode = 10;
constexpr uint32_t kMeasureShaBytes = 256u * 1024u;  // the application budget (linker.ld)
constexpr m7::Reg32 kScbVtor{0xE000ED08u};
constexpr uint32_t kIcsrPendStClr = 1u << 25;
constexpr uint32_t kAppRamBegin = 0x20000000u, kAppRamEnd = 0x20014000u;  // app_slot.ld: RAM and STACK

volatile uint32_t g_now_ms = 0;

}  // namespace

extern "C" void SysTick_Handler() { g_now_ms = g_now_ms + 1u; }
extern "C" void PendSV_Handler() {}

namespace {

// SSRAM1 as the board's NOR flash (reads are memcpy: memory-mapped, as the
// STM32F7's flash is).
class Ssram1Flash final : public boot::BootFlash {
 public:
  const boot::FlashLayout& layout() const override { return boot::kBoardLayout; }

  bool read(uint32_t offset, uint8_t* out, uint32_t n) override {
    if (!in_flash(offset, n)) return false;
    __builtin_memcpy(out, at(offset), n);
    return true;
  }

  bool erase_page(uint32_t offset) override {
    const uint32_t page = boot::kBoardLayout.page_bytes;
    if (offset % page != 0 || !writable(offset, page)) return false;
    volatile uint32_t* w = words(offset);
    for (uint32_t i = 0; i < page / 4u; ++i) w[i] = boot::kErasedWord;
    return true;
  }

  // NOR: each stored word becomes old & new (a program only clears bits).
  bool program(uint32_t offset, const uint8_t* in, uint32_t n) override {
    if (offset % boot::kFlashWordBytes != 0 || n % boot::kFlashWordBytes != 0 || !writable(offset, n)) return false;
    volatile uint32_t* w = words(offset);
    for (uint32_t i = 0; i < n / 4u; ++i) {
      const uint8_t* b = in + 4u * i;
      const uint32_t v = uint32_t{b[0]} | uint32_t{b[1]} << 8 | uint32_t{b[2]} << 16 | uint32_t{b[3]} << 24;
      w[i] = w[i] & v;
    }
    return true;
  }

 private:
  static bool in_flash(uint32_t offset, uint32_t n) {
    return n <= boot::kBoardLayout.total_bytes() && offset <= boot::kBoardLayout.total_bytes() - n;
  }
  // The bootloader's own region is never written (the bench's SWD writes it).
  static bool writable(uint32_t offset, uint32_t n) {
    return in_flash(offset, n) && offset >= boot::kBoardLayout.bootloader.end();
  }
  // The address hidden from the optimiser (an empty asm "changes" it): at 0
  // it is still flash, not a null pointer to reason about.
  static const uint8_t* at(uint32_t offset) {
    uintptr_t a = uintptr_t{boot::kBoardLayout.base_address} + offset;
    __asm__("" : "+r"(a));
    return reinterpret_cast<const uint8_t*>(a);
  }
  static volatile uint32_t* words(uint32_t offset) {
    return reinterpret_cast<volatile uint32_t*>(uintptr_t{boot::kBoardLayout.base_address} + offset);
  }
};

// No CAN controller (see the top): counts what the logic sends.
class CountingCan final : public boot::BootCan {
 public:
  uint32_t hellos = 0, others = 0;
  bool send(const CanFrame& f) override {
    if ((f.id >> 6) == static_cast<uint32_t>(boot::kTypeHello)) {
      ++hellos;
    } else {
      ++others;
    }
    return true;
  }
};

Ssram1Flash g_flash;
CountingCan g_can;
const boot::BootConfig kConfig{kNode, kHardwareId, boot::kSigningPublicKey};
boot::Bootloader g_bl(g_flash, g_can, kConfig);  // static: its segment buffer is not on the stack

char* append(char* p, const char* s) {
  while (*s) *p++ = *s++;
  return p;
}
char* append_u32(char* p, uint32_t v) {
  char d[10];
  int n = 0;
  do {
    d[n++] = static_cast<char>('0' + v % 10u);
    v /= 10u;
  } while (v && n < 10);
  while (n) *p++ = d[--n];
  return p;
}
char* append_hex(char* p, uint32_t v) {
  static const char hex[] = "0123456789ABCDEF";
  p = append(p, "0x");
  for (int i = 7; i >= 0; --i) *p++ = hex[(v >> (4 * i)) & 0xFu];
  return p;
}

uint32_t stack_peak_bytes() {
  const uint32_t* p = &__stack_bottom;
  while (p < &__stack_top && *p == m7::kStackPaint) ++p;
  return static_cast<uint32_t>(reinterpret_cast<uintptr_t>(&__stack_top) - reinterpret_cast<uintptr_t>(p));
}

// Whether the semihosting command line holds this word.
bool has_word(const char* cmd, const char* word) {
  for (const char* p = cmd; *p;) {
    while (*p == ' ') ++p;
    const char* w = word;
    const char* q = p;
    while (*w && *q == *w) ++q, ++w;
    if (*w == '\0' && (*q == ' ' || *q == '\0')) return true;
    while (*p && *p != ' ') ++p;
  }
  return false;
}

void start_millisecond_tick() {
  m7::kSysTickLoad.write(kSysTickHz / 1000u - 1u);
  m7::kSysTickVal.write(0);
  m7::kSysTickCtrl.write(7u);  // processor clock, interrupt, enable
}

// The primitives alone, for the instruction counts (the `measure` word).
void measure_primitives() {
  uint8_t digest[image::kDigestBytes];
  magstride_boot_mark_sha_begin();
  const bool read_ok = boot::flash_sha256(g_flash, boot::kBoardLayout.application.offset + image::kHeaderBytes,
                                          kMeasureShaBytes, digest);
  magstride_boot_mark_sha_end();
  uint8_t raw[image::kHeaderBytes];
  const bool header_ok = g_flash.read(boot::kBoardLayout.application.offset, raw, sizeof raw);
  magstride_boot_mark_sig_begin();
  const int sig = crypto_sign_ed25519_verify_detached(raw + image::kSignatureOffset, raw, image::kSignedBytes,
                                                      boot::kSigningPublicKey);
  magstride_boot_mark_sig_end();
  char line[160];
  char* p = append(line, "magstride-boot-m7: measured SHA-256 of ");
  p = append_u32(p, kMeasureShaBytes);
  p = append(p, read_ok ? " B, one Ed25519 verify (" : " B (read failed), one Ed25519 verify (");
  p = append(p, header_ok && sig == 0 ? "valid)\n" : "invalid)\n");
  *p = '\0';
  semihost::write0(line);
}

// Why the application slot does not start: the check's answer, for the report.
const char* slot_status() {
  boot::ImageExpect expect;
  expect.target = boot::ImageTarget::kApplication;
  expect.hardware_id = kHardwareId;
  expect.public_key = boot::kSigningPublicKey;
  return boot::boot_status_name(boot::check_image(g_flash, boot::kBoardLayout.application, expect));
}

void report_start(const boot::Bootloader& bl, uint32_t ms) {
  const image::Header& h = bl.application_header();
  char line[200];
  char* p = append(line, "magstride-boot-m7: starting the application ");
  for (int i = 0; i < 3; ++i) {
    p = append_u32(p, h.version[i]);
    p = append(p, i < 2 ? "." : "");
  }
  p = append(p, " (");
  p = append_u32(p, h.payload_bytes);
  p = append(p, " B, digest and signature ok) at ");
  p = append_hex(p, boot::kBoardAppVectorsAddress);
  p = append(p, " after ");
  p = append_u32(p, ms);
  p = append(p, " ms; stack_peak_bytes ");
  p = append_u32(p, stack_peak_bytes());
  p = append(p, "\n");
  *p = '\0';
  semihost::write0(line);
}

void report_wait(const char* why, const char* status) {
  char line[240];
  char* p = append(line, "magstride-boot-m7: waiting for an update: ");
  p = append(p, why);
  p = append(p, " (application slot: ");
  p = append(p, status);
  p = append(p, "); stack_peak_bytes ");
  p = append_u32(p, stack_peak_bytes());
  p = append(p, "\n");
  *p = '\0';
  semihost::write0(line);
}

// The signed image's first two vectors make sense for this slot: the stack
// pointer word-aligned in the RAM an application may use (app_slot.ld:
// 0x20000000-0x20014000 inclusive of its top), the reset vector a Thumb
// address inside the payload. A correctly signed image linked for another
// address (magstride-fw-m7-qemu.elf, linked at 0) fails here instead of
// faulting after the jump.
bool vectors_fit(const image::Header& h) {
  const volatile uint32_t* v = reinterpret_cast<const volatile uint32_t*>(uintptr_t{boot::kBoardAppVectorsAddress});
  const uint32_t sp = v[0], entry = v[1];
  const uint32_t code_end = boot::kBoardAppVectorsAddress + h.payload_bytes;
  const bool sp_ok = sp % 8u == 0 && sp > kAppRamBegin && sp <= kAppRamEnd;
  const bool entry_ok = (entry & 1u) != 0 && entry > boot::kBoardAppVectorsAddress && entry < code_end;
  return sp_ok && entry_ok;
}

// Leaves for the application as a reset would enter it: the tick stopped and
// its pending bit cleared, VTOR at its vectors, MSP from its vector 0, its
// reset vector called. Interrupts stay enabled (PRIMASK as after a reset).
[[noreturn]] void jump_to_application(uint32_t vectors) {
  m7::kSysTickCtrl.write(0);
  m7::kScbIcsr.write(kIcsrPendStClr);
  const volatile uint32_t* v = reinterpret_cast<const volatile uint32_t*>(uintptr_t{vectors});
  const uint32_t sp = v[0], entry = v[1];
  kScbVtor.write(vectors);
  m7::dsb_isb();
  __asm__ volatile("msr msp, %0\n bx %1" : : "r"(sp), "r"(entry) : "memory");
  __builtin_unreachable();
}

// Starts the application when its vectors fit its slot (does not return);
// otherwise tells the logic so and returns.
void try_start(boot::Bootloader& bl) {
  if (vectors_fit(bl.application_header())) {
    report_start(bl, g_now_ms);
    jump_to_application(boot::kBoardAppVectorsAddress);
  }
  bl.start_failed(g_now_ms);
}

}  // namespace

// Called by Reset_Handler (startup.cpp).
extern "C" int magstride_main() {
  char cmd[128] = {};
  if (!semihost::cmdline(cmd, sizeof cmd)) cmd[0] = '\0';
  const bool boot_select = has_word(cmd, "boot-select");
  start_millisecond_tick();
  if (has_word(cmd, "measure")) measure_primitives();

  boot::Bootloader& bl = g_bl;
  magstride_boot_mark_reset_begin();
  const boot::BootDecision d = bl.at_reset(boot_select, g_now_ms);
  magstride_boot_mark_reset_end();
  const char* why = boot_select ? "BOOT selected" : "no valid application";
  if (d == boot::BootDecision::kStartApplication) {
    try_start(bl);
    why = "its vectors do not point into the slot (linked for another address?)";
  }
  report_wait(why, slot_status());
  // Waiting: the logic's hellos and timeouts (no request can arrive here).
  const uint32_t since = g_now_ms;
  while (g_now_ms - since < kQemuWaitMs) {
    bl.poll(g_now_ms);
    if (bl.start_requested()) try_start(bl);
    __asm__ volatile("wfi");
  }
  char line[160];
  char* p = append(line, "magstride-boot-m7: no CAN controller in QEMU (port gap): ");
  p = append_u32(p, g_can.hellos);
  p = append(p, " hellos sent in ");
  p = append_u32(p, kQemuWaitMs);
  p = append(p, " ms, no request; exiting\n");
  *p = '\0';
  semihost::write0(line);
  return kWaitExitCode;
}
