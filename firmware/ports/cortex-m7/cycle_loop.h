// What every Cortex-M7 board runs once its NavApp is built: SysTick at the
// sample rate drives NavApp::cycle() in its interrupt; thread mode runs the
// deferred T_c/C_c fit and sleeps otherwise, so the fit never delays a
// sample; the CMSDK watchdog (50 ms, 20 cycles) is kicked by every cycle.
// The boards differ only in where the samples come from and where the frames
// go (qemu_main.cpp: a SIL stream through the emulators; board_main.cpp: the
// parts on the SPI controllers).
#pragma once

#include <cstdint>

#include "firmware/app/nav_app.h"

namespace magstride::m7 {

// Faults the QEMU board injects on request to test the port's fault paths;
// the boot's image injects none.
struct InjectedFaults {
  bool hang = false;       // the cycle stops after 100 samples: the watchdog's case
  bool bus_fault = false;  // thread mode touches an unmapped address once running
};

// Runs app's cycles until its input ends (cycle() false), then stops SysTick
// and the watchdog; returns how many deferred fits ran.
uint32_t run_cycles(NavApp& app, float rate_hz, const InjectedFaults& inject);

// True if this boot follows a watchdog reset (the NMI wrote the cause into
// .noinit RAM); the cause is cleared, so it is reported once.
bool take_watchdog_reset();

// High-water mark of the painted stack (startup.cpp paints it).
uint32_t stack_peak_bytes();

}  // namespace magstride::m7
