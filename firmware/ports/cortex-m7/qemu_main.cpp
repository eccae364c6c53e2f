// The QEMU board (mps2-an500): the SIL stream, read by semihosting, feeds the
// register-level emulators that the real drivers then read
// (SilSensorSource); the frames go to a candump log the same way. This board
// alone links the emulators; the boot's image (board_main.cpp) has the parts
// on its SPI controllers instead. The cycle itself is cycle_loop.h's.
//
// Semihosting command line (qemu -semihosting-config enable=on,arg=INPUT.bin,
// arg=OUTPUT.log[,arg=fault|hang|outage]):
//   fault: touch an unmapped address once running (tests the fault path)
//   hang:  stop the cycle after 100 samples (tests the watchdog: its NMI
//          resets the MCU, the boot after it runs the stream from the start
//          with the `watchdog` health flag, and does not hang again)
//   outage: the remote IMU's link down for samples 9000-9399 (1 s at 400 Hz;
//          tools/budgets counts the corrector's search after it)
#include <cstddef>
#include <cstdint>
#include <new>

#include "common/pipeline/pipeline_defaults.h"
#include "common/protocol/candump_log.h"
#include "common/protocol/sil_stream.h"
#include "firmware/app/nav_app.h"
#include "firmware/app/sil_source.h"
#include "firmware/ports/cortex-m7/cycle_loop.h"
#include "firmware/ports/cortex-m7/semihosting.h"

using namespace magstride;

namespace {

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

void outage_hook(uint32_t k, SilEmulators& e, void*) {
  if (k == 9000u) e.imu[kLeftFoot].set_link(false);
  if (k == 9400u) e.imu[kLeftFoot].set_link(true);
}

// The semihosting command line split at spaces into at most 4 words; their count.
int split_cmdline(char* cmd, const char* args[4]) {
  int argc = 0;
  for (char* p = cmd; *p && argc < 4;) {
    while (*p == ' ') *p++ = '\0';
    if (!*p) break;
    args[argc++] = p;
    while (*p && *p != ' ') ++p;
  }
  return argc;
}

// The run's summary line on QEMU's console (test_firmware_sil.py and
// tools/budgets read it).
void report(const NavApp& app, uint32_t fits) {
  char line[256];
  char* p = line;
  p = append(p, "magstride-fw-m7: samples ");
  p = append_int(p, app.samples());
  p = append(p, ", frames ");
  p = append_int(p, g_sink.frames);
  p = append(p, ", fits ");
  p = append_int(p, fits);
  p = append(p, " (applied ");
  p = append_int(p, app.health().fits_applied);
  p = append(p, ", late ");
  p = append_int(p, app.health().late_fits);
  p = append(p, "), missed deadlines ");
  p = append_int(p, app.health().missed_deadlines);
  p = append(p, ", stack_peak_bytes ");
  p = append_int(p, m7::stack_peak_bytes());
  p = append(p, ", end right [mm] ");
  const Vec3<float>& R = app.pipeline().foot(kRightFoot).state().pos_n_m;
  for (int i = 0; i < 3; ++i) {
    p = append_int(p, static_cast<int64_t>(R(i) * 1000.f));
    p = append(p, i < 2 ? " " : "\n");
  }
  *p = '\0';
  semihost::write0(line);
}

}  // namespace

// Called by Reset_Handler (C++ forbids calling main itself).
extern "C" int magstride_main() {
  char cmd[256] = {};
  if (!semihost::cmdline(cmd, sizeof cmd)) {
    semihost::write0("magstride-fw-m7: no command line (INPUT.bin OUTPUT.log)\n");
    return 2;
  }
  const char* args[4] = {nullptr, nullptr, nullptr, nullptr};
  const int argc = split_cmdline(cmd, args);
  // -semihosting-config ...,arg=INPUT,arg=OUTPUT[,arg=fault]: exactly these.
  if (argc < 2) {
    semihost::write0("magstride-fw-m7: usage: INPUT.bin OUTPUT.log [fault]\n");
    return 2;
  }
  g_reader.fd = semihost::open(args[0], 1);
  g_sink.fd = semihost::open(args[1], 5);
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
  cfg.relpose.fit_in_step = false;  // thread mode runs it (cycle_loop.h)
  auto* source = new (g_source_storage)
      SilSensorSource(&g_reader, static_cast<uint32_t>(1e6f / h.rate_hz + 0.5f), &g_sink);
  AppOptions opt;  // node 1, as the posix build's default
  opt.hardware_id = 0x4D530000u + opt.node;
  opt.sample_rate_hz = h.rate_hz;
  NavApp* app = new (g_app_storage) NavApp(cfg, opt, source);
  app->set_fault(source->init());
  const bool after_watchdog = m7::take_watchdog_reset();
  if (after_watchdog) {
    app->set_fault(kFaultWatchdog);
    semihost::write0("magstride-fw-m7: booted after a watchdog reset\n");
  }

  m7::InjectedFaults inject;
  inject.bus_fault = argc >= 3 && args[2][0] == 'f';
  inject.hang = argc >= 3 && args[2][0] == 'h' && !after_watchdog;
  if (argc >= 3 && args[2][0] == 'o') source->set_hook(outage_hook, nullptr);
  const uint32_t fits = m7::run_cycles(*app, h.rate_hz, inject);
  semihost::close(g_reader.fd);
  semihost::close(g_sink.fd);
  report(*app, fits);
  return (g_sink.io_error || source->stream_error()) ? 1 : 0;
}
