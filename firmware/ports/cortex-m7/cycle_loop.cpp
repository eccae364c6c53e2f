#include "firmware/ports/cortex-m7/cycle_loop.h"

#include "firmware/ports/cortex-m7/cortex_m7.h"

extern "C" uint32_t __stack_bottom, __stack_top;
extern "C" volatile uint32_t g_reset_cause;  // startup.cpp, in .noinit

// Instruction-count markers for tools/budgets' QEMU plugin: it counts what
// runs between begin and end. noinline and non-empty so each keeps its own
// address.
extern "C" __attribute__((noinline)) void magstride_mark_cycle_begin() { __asm__ volatile("nop"); }
extern "C" __attribute__((noinline)) void magstride_mark_cycle_end() { __asm__ volatile("nop"); }
extern "C" __attribute__((noinline)) void magstride_mark_fit_begin() { __asm__ volatile("nop"); }
extern "C" __attribute__((noinline)) void magstride_mark_fit_end() { __asm__ volatile("nop"); }

namespace {

constexpr uint32_t kSysTickHz = 25000000u;  // mps2's SYSCLK; the boot: its core clock

magstride::NavApp* g_app = nullptr;
volatile bool g_done = false;
bool g_inject_hang = false;

}  // namespace

extern "C" void SysTick_Handler() {
  using namespace magstride;
  if (g_app == nullptr || g_done) return;
  m7::kWdogIntClr.write(1u);  // kick: reloads the counter
  if (g_inject_hang && g_app->samples() > 100) {
    for (;;) __asm__ volatile("nop");  // a cycle that never ends: the watchdog's case
  }
  magstride_mark_cycle_begin();
  const bool more = g_app->cycle();
  magstride_mark_cycle_end();
  if (!more) g_done = true;
  // The next tick already pending: this cycle overran its period.
  if (m7::kScbIcsr.read() & m7::kIcsrPendStSet) g_app->note_missed_deadline();
}

extern "C" void PendSV_Handler() {}

namespace magstride::m7 {

uint32_t run_cycles(NavApp& app, float rate_hz, const InjectedFaults& inject) {
  g_inject_hang = inject.hang;
  g_app = &app;
  // Watchdog: 50 ms (20 cycles) without a kick from the cycle ends the run.
  kWdogLock.write(kWdogUnlock);
  kWdogLoad.write(kSysTickHz / 20u);
  kWdogControl.write(3u);  // interrupt (NMI) and reset enable
  // SysTick at the stream's rate, highest priority; thread mode is below it.
  kScbShpr3.write((kScbShpr3.read() & 0x00FFFFFFu) | 0x00000000u);
  kSysTickLoad.write(static_cast<uint32_t>(float(kSysTickHz) / rate_hz + 0.5f) - 1u);
  kSysTickVal.write(0);
  kSysTickCtrl.write(7u);  // processor clock, interrupt, enable

  uint32_t fits = 0;
  while (!g_done) {
    if (inject.bus_fault && app.samples() > 10) {
      (void)*reinterpret_cast<volatile uint32_t*>(0xF0000000u);  // unmapped: BusFault
    }
    if (app.fit_pending()) {
      magstride_mark_fit_begin();
      app.background();
      magstride_mark_fit_end();
      ++fits;
    } else {
      __asm__ volatile("wfi");
    }
  }
  kSysTickCtrl.write(0);
  kWdogControl.write(0u);
  return fits;
}

bool take_watchdog_reset() {
  const bool after_watchdog = g_reset_cause == kResetCauseWatchdog;
  g_reset_cause = 0u;
  return after_watchdog;
}

uint32_t stack_peak_bytes() {
  const uint32_t* p = &__stack_bottom;
  while (p < &__stack_top && *p == kStackPaint) ++p;
  return static_cast<uint32_t>(reinterpret_cast<uintptr_t>(&__stack_top) - reinterpret_cast<uintptr_t>(p));
}

}  // namespace magstride::m7
