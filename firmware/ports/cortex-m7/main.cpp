// The Cortex-M7 image: SysTick at the sample rate drives NavApp::cycle() in
// its interrupt; thread mode runs the deferred T_c/C_c fit and sleeps
// otherwise, so the fit never delays a sample. In QEMU (mps2-an500) the SIL
// stream, read by semihosting, feeds the register-level emulators that the
// real drivers then read (SilSensorSource); the frames go to a candump log
// the same way. On the boot, the SPI peripheral replaces the emulators.
//
// Semihosting command line (qemu -semihosting-config enable=on,arg=INPUT.bin,
// arg=OUTPUT.log[,arg=fault|hang]):
//   fault: touch an unmapped address once running (tests the fault path)
//   hang:  stop the cycle after 100 samples (tests the watchdog: its NMI
//          resets the MCU, the boot after it runs the stream from the start
//          with the `watchdog` health flag, and does not hang again)
//   outage: the remote IMU's link down for samples 9000-9399 (1 s at 400 Hz;
//          tools/budgets counts the corrector's search after it)
#include <cstddef>
#include <cstdint>
#include <new>

#include "common/protocol/candump_log.h"
#include "common/protocol/sil_stream.h"
#include "firmware/app/nav_app.h"
#include "firmware/app/sil_source.h"
#include "firmware/ports/cortex-m7/cortex_m7.h"
#include "firmware/ports/cortex-m7/semihosting.h"

using namespace magstride;

extern "C" uint32_t __stack_bottom, __stack_top;

// Instruction-count markers for tools/budgets' QEMU plugin: it counts what
// runs between begin and end. noinline and non-empty so each keeps its own
// address.
extern "C" __attribute__((noinline)) void magstride_mark_cycle_begin() { __asm__ volatile("nop"); }
extern "C" __attribute__((noinline)) void magstride_mark_cycle_end() { __asm__ volatile("nop"); }
extern "C" __attribute__((noinline)) void magstride_mark_fit_begin() { __asm__ volatile("nop"); }
extern "C" __attribute__((noinline)) void magstride_mark_fit_end() { __asm__ volatile("nop"); }

namespace {

constexpr uint32_t kSysTickHz = 25000000u;  // mps2's SYSCLK; the boot: its core clock

class SemihostReader : public ByteReader {
 public:
  int fd = -1;
  size_t read(void* buf, size_t n) override { return semihost::read(fd, buf, n); }
};

class SemihostSink : public FrameSink {
 public:
  int fd = -1;
  uint32_t frames = 0;
  bool io_error = false;
  void send(const CanFrame& f, int64_t time_us) override {
    char line[128];
    const size_t n = format_candump_line(f, time_us, "can0", line, sizeof line);
    if (semihost::write(fd, line, n) != n) io_error = true;
    ++frames;
  }
};

SemihostReader g_reader;
SemihostSink g_sink;
alignas(SilSensorSource) unsigned char g_source_storage[sizeof(SilSensorSource)];
alignas(NavApp) unsigned char g_app_storage[sizeof(NavApp)];
NavApp* g_app = nullptr;
volatile bool g_done = false;

char* append(char* p, const char* s) {
  while (*s) *p++ = *s++;
  return p;
}
char* append_int(char* p, int64_t v) {
  char d[24];
  int n = 0;
  const bool neg = v < 0;
  uint64_t u = neg ? static_cast<uint64_t>(-v) : static_cast<uint64_t>(v);
  do {
    d[n++] = static_cast<char>('0' + u % 10u);
    u /= 10u;
  } while (u && n < 24);
  if (neg) *p++ = '-';
  while (n) *p++ = d[--n];
  return p;
}

uint32_t stack_peak_bytes() {
  const uint32_t* p = &__stack_bottom;
  while (p < &__stack_top && *p == m7::kStackPaint) ++p;
  return static_cast<uint32_t>(reinterpret_cast<uintptr_t>(&__stack_top) - reinterpret_cast<uintptr_t>(p));
}

}  // namespace

bool g_inject_hang = false;

void outage_hook(uint32_t k, SilEmulators& e, void*) {
  if (k == 9000u) e.imu[kLeftFoot].set_link(false);
  if (k == 9400u) e.imu[kLeftFoot].set_link(true);
}
extern "C" volatile uint32_t g_reset_cause;

extern "C" void SysTick_Handler() {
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

// Called by Reset_Handler (C++ forbids calling main itself).
extern "C" int magstride_main() {
  char cmd[256] = {};
  if (!semihost::cmdline(cmd, sizeof cmd)) {
    semihost::write0("magstride-fw-m7: no command line (INPUT.bin OUTPUT.log)\n");
    return 2;
  }
  const char* args[4] = {nullptr, nullptr, nullptr, nullptr};
  int argc = 0;
  for (char* p = cmd; *p && argc < 4;) {
    while (*p == ' ') *p++ = '\0';
    if (!*p) break;
    args[argc++] = p;
    while (*p && *p != ' ') ++p;
  }
  // -semihosting-config ...,arg=INPUT,arg=OUTPUT[,arg=fault]: exactly these.
  const int a0 = 0;
  if (argc - a0 < 2) {
    semihost::write0("magstride-fw-m7: usage: INPUT.bin OUTPUT.log [fault]\n");
    return 2;
  }
  g_reader.fd = semihost::open(args[a0], 1);
  g_sink.fd = semihost::open(args[a0 + 1], 5);
  if (g_reader.fd < 0 || g_sink.fd < 0) {
    semihost::write0("magstride-fw-m7: cannot open the input or the output\n");
    return 1;
  }
  uint8_t hb[SilHeader::kBytes];
  SilHeader h;
  if (semihost::read(g_reader.fd, hb, sizeof hb) != sizeof hb || !decode_sil_header(hb, sizeof hb, h)) {
    semihost::write0("magstride-fw-m7: not a SIL stream (bad header)\n");
    return 1;
  }
  PipelineConfig<float> cfg = sil_pipeline_config(h);
  SensorIo::configure_screen(cfg);
  cfg.relpose.fit_in_step = false;  // thread mode runs it (below)
  auto* source = new (g_source_storage)
      SilSensorSource(&g_reader, static_cast<uint32_t>(1e6f / h.rate_hz + 0.5f), &g_sink);
  AppOptions opt;  // node 1, as the posix build's default
  opt.hardware_id = 0x4D530000u + opt.node;
  opt.sample_rate_hz = h.rate_hz;
  g_app = new (g_app_storage) NavApp(cfg, opt, source);
  g_app->set_fault(source->init());
  const bool after_watchdog = g_reset_cause == m7::kResetCauseWatchdog;
  g_reset_cause = 0u;
  if (after_watchdog) {
    g_app->set_fault(kFaultWatchdog);
    semihost::write0("magstride-fw-m7: booted after a watchdog reset\n");
  }

  const bool inject_fault = argc - a0 >= 3 && args[a0 + 2][0] == 'f';
  g_inject_hang = argc - a0 >= 3 && args[a0 + 2][0] == 'h' && !after_watchdog;
  if (argc - a0 >= 3 && args[a0 + 2][0] == 'o') source->set_hook(outage_hook, nullptr);
  // Watchdog: 50 ms (20 cycles) without a kick from the cycle ends the run.
  m7::kWdogLock.write(m7::kWdogUnlock);
  m7::kWdogLoad.write(kSysTickHz / 20u);
  m7::kWdogControl.write(3u);  // interrupt (NMI) and reset enable
  // SysTick at the stream's rate, highest priority; thread mode is below it.
  m7::kScbShpr3.write((m7::kScbShpr3.read() & 0x00FFFFFFu) | 0x00000000u);
  m7::kSysTickLoad.write(static_cast<uint32_t>(float(kSysTickHz) / h.rate_hz + 0.5f) - 1u);
  m7::kSysTickVal.write(0);
  m7::kSysTickCtrl.write(7u);  // processor clock, interrupt, enable

  uint32_t fits = 0;
  while (!g_done) {
    if (inject_fault && g_app->samples() > 10) {
      (void)*reinterpret_cast<volatile uint32_t*>(0xF0000000u);  // unmapped: BusFault
    }
    if (g_app->fit_pending()) {
      magstride_mark_fit_begin();
      g_app->background();
      magstride_mark_fit_end();
      ++fits;
    } else {
      __asm__ volatile("wfi");
    }
  }
  m7::kSysTickCtrl.write(0);
  m7::kWdogControl.write(0u);
  semihost::close(g_reader.fd);
  semihost::close(g_sink.fd);

  char line[256];
  char* p = line;
  p = append(p, "magstride-fw-m7: samples ");
  p = append_int(p, g_app->samples());
  p = append(p, ", frames ");
  p = append_int(p, g_sink.frames);
  p = append(p, ", fits ");
  p = append_int(p, fits);
  p = append(p, " (applied ");
  p = append_int(p, g_app->health().fits_applied);
  p = append(p, ", late ");
  p = append_int(p, g_app->health().late_fits);
  p = append(p, "), missed deadlines ");
  p = append_int(p, g_app->health().missed_deadlines);
  p = append(p, ", stack_peak_bytes ");
  p = append_int(p, stack_peak_bytes());
  p = append(p, ", end right [mm] ");
  const Vec3<float>& R = g_app->pipeline().foot(kRightFoot).state().pos_n_m;
  for (int i = 0; i < 3; ++i) {
    p = append_int(p, static_cast<int64_t>(R(i) * 1000.f));
    p = append(p, i < 2 ? " " : "\n");
  }
  *p = '\0';
  semihost::write0(line);
  return (g_sink.io_error || source->stream_error()) ? 1 : 0;
}
