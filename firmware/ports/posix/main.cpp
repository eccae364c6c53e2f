// magstride-fw-posix: the firmware application as a Linux process (software
// in the loop). Samples come from a SIL stream (magstride-sil-pack makes one
// from any recording), frames go to a candump-format log and/or a SocketCAN
// interface. The same NavApp as the Cortex-M7 image; here cycle() and
// background() simply alternate, on a thread of their own whose stack is
// painted beforehand, so that the summary can say how deep they went.
#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include <net/if.h>
#include <pthread.h>
#include <time.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>
#include <linux/can.h>
#include <linux/can/raw.h>

#include <CLI/CLI.hpp>

#include "common/field/calibration_blob.h"
#include "common/pipeline/pipeline_defaults.h"
#include "common/protocol/candump_log.h"
#include "common/protocol/sil_stream.h"
#include "firmware/app/nav_app.h"
#include "firmware/app/sil_source.h"
#include "firmware/ports/posix/socketcan.h"

using namespace magstride;

namespace {

[[noreturn]] void die(const std::string& m, int code = 2) {
  std::fprintf(stderr, "magstride-fw-posix: %s\n", m.c_str());
  std::exit(code);
}

struct PosixOptions {
  std::string input, output, iface = "can0", socketcan, summary_json, calibration;
  bool quiet = false;
  long node = 1;
  long long hardware_id = -1;  // < 0: 0x4D530000 + node
};

// The executable is a host process and may throw: only the libraries it
// links (the app and the pipeline) are built without exceptions. Exits with
// 0 after --help, 2 on bad usage.
PosixOptions parse_options(int argc, char** argv) {
  CLI::App app{
      "Runs the firmware application on a SIL stream (see magstride-sil-pack) and\n"
      "writes its CAN frames as a candump log (can-utils `candump -l` format).",
      "magstride-fw-posix"};
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.get_formatter()->column_width(20);
  PosixOptions o;
  app.add_option("--input", o.input,
                 "SIL stream ('-': standard input, e.g. a pipe from a\n"
                 "program that joins streams, as tools/soak does)")
      ->type_name("FILE")
      ->required();
  app.add_option("--output", o.output, "candump log (written atomically; '-' for stdout)")->type_name("FILE");
  app.add_option("--iface", o.iface, "interface name written in the log (default can0)")->type_name("NAME");
  app.add_option("--socketcan", o.socketcan, "also send every frame on this SocketCAN interface")->type_name("NAME");
  app.add_option("--node", o.node, "CAN node id, 0..63 (default 1): one per boot pair on a bus")
      ->type_name("N")
      ->check(CLI::Range(0L, long(can::kNodeCount - 1)));
  app.add_option("--hardware-id", o.hardware_id,
                 "the board id the Identity frame reports (default 0x4D530000\n"
                 "+ node: \"MS\" and the node, for the posix build)")
      ->type_name("X")
      ->check(CLI::Range(0LL, 0xFFFFFFFFLL).description("32-bit"));
  app.add_option("--summary-json", o.summary_json,
                 "at the end, one JSON object (written atomically):\n"
                 "samples, frames, fits_applied, missed_deadlines (cycles\n"
                 "whose own wall-clock time, the stream's read excluded,\n"
                 "exceeded the sample period; a shared machine's\n"
                 "preemption counts), max_cycle_us, and the same by the\n"
                 "thread's CPU time (missed_deadlines_cpu,\n"
                 "max_cycle_cpu_us), max_fit_us,\n"
                 "max_stack_bytes (the app loop's deepest stack below its\n"
                 "thread's entry, x86-64, from a painted 1 MiB stack),\n"
                 "fault_flags, and per foot the sample screen's counters,\n"
                 "numeric_resets and non_finite_outputs")
      ->type_name("F");
  app.add_option("--calibration", o.calibration,
                 "the magnet's calibration blob (magstride-calib export; the\n"
                 "posix bootloader passes the installed one): decoded and\n"
                 "checked, and its CRC-32 reported in the Identity frame.\n"
                 "The field model itself still comes from the SIL header")
      ->type_name("BLOB");
  app.add_flag("--quiet", o.quiet, "no summary on stderr");
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help
    std::exit(app.exit(e));
  } catch (const CLI::ParseError& e) {
    die(std::string(e.what()) + " (see --help)");
  }
  return o;
}

// The blob's CRC-32 (the Identity frame's calibration_crc), after it decodes.
uint32_t calibration_crc(const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) die("--calibration " + path + ": " + std::strerror(errno), 1);
  std::vector<uint8_t> blob(FieldCalibration::kMaxBlobBytes + 1);
  const size_t n = std::fread(blob.data(), 1, blob.size(), f);
  std::fclose(f);
  auto cal = std::make_unique<FieldCalibration>();
  size_t at = 0;
  const BlobStatus st = n > FieldCalibration::kMaxBlobBytes ? BlobStatus::kBadSize
                                                            : decode_calibration(blob.data(), n, *cal, &at);
  if (st != BlobStatus::kOk) {
    die("--calibration " + path + ": " + blob_status_text(st) + " at byte " + std::to_string(at), 1);
  }
  return crc32_ieee(blob.data(), n);
}

int64_t clock_ns(clockid_t id) {
  struct timespec ts;
  clock_gettime(id, &ts);
  return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}
int64_t now_ns() { return clock_ns(CLOCK_MONOTONIC); }
// The thread's own CPU time: the wall clock less the time others ran on its core.
int64_t cpu_ns() { return clock_ns(CLOCK_THREAD_CPUTIME_ID); }

// Keeps the time spent reading: on the boot the sample waits in the part's
// registers, here it may wait on a pipe, which is no part of the cycle.
class FileReader : public ByteReader {
 public:
  explicit FileReader(FILE* f) : f_(f) {}
  size_t read(void* buf, size_t n) override {
    const int64_t t0 = now_ns();
    const size_t got = std::fread(buf, 1, n, f_);
    read_ns_ += now_ns() - t0;
    return got;
  }
  int64_t read_ns_ = 0;

 private:
  FILE* f_;
};

class LogSink : public FrameSink {
 public:
  LogSink(FILE* log, const std::string& iface, int can_fd) : log_(log), iface_(iface), can_fd_(can_fd) {}
  void send(const CanFrame& f, int64_t time_us) override {
    char line[128];
    const size_t n = format_candump_line(f, time_us, iface_.c_str(), line, sizeof line);
    if (log_ && std::fwrite(line, 1, n, log_) != n) write_error_ = true;
    if (can_fd_ >= 0) {
      struct can_frame cf;
      std::memset(&cf, 0, sizeof cf);
      cf.can_id = f.id | ((f.flags & CanFrame::kExtended) ? CAN_EFF_FLAG : 0u);
      cf.can_dlc = f.len;
      std::memcpy(cf.data, f.data, 8);
      if (::write(can_fd_, &cf, sizeof cf) != static_cast<ssize_t>(sizeof cf)) ++can_errors_;
    }
    ++frames_;
  }
  bool write_error_ = false;
  unsigned can_errors_ = 0, frames_ = 0;

 private:
  FILE* log_;
  std::string iface_;
  int can_fd_;
};

int open_socketcan(const std::string& name) {
  std::string error;
  const int fd = posix::open_socketcan(name, nullptr, 0, &error);
  if (fd < 0) die("socketcan: " + error, 1);
  return fd;
}

struct LoopStats {
  uint32_t missed_deadlines = 0, missed_deadlines_cpu = 0;
  int64_t max_cycle_ns = 0, max_cycle_cpu_ns = 0, max_fit_ns = 0;
  uintptr_t entry_sp = 0;
};

struct LoopArgs {
  NavApp* app;
  FileReader* reader;
  int64_t period_ns;
  LoopStats stats;
};

void* app_loop(void* p) {
  LoopArgs& a = *static_cast<LoopArgs*>(p);
  volatile unsigned char here = 0;
  a.stats.entry_sp = reinterpret_cast<uintptr_t>(&here);
  for (;;) {
    const int64_t r0 = a.reader->read_ns_, t0 = now_ns(), c0 = cpu_ns();
    const bool more = a.app->cycle();
    const int64_t c1 = cpu_ns(), read = a.reader->read_ns_ - r0;
    const int64_t dt = now_ns() - t0 - read;
    if (!more) break;
    if (dt > a.stats.max_cycle_ns) a.stats.max_cycle_ns = dt;
    if (dt > a.period_ns) ++a.stats.missed_deadlines;
    // The read's CPU time is small (a buffered copy); its wall time, waiting
    // on a pipe, is not CPU at all, so the CPU figure keeps it.
    const int64_t dc = c1 - c0;
    if (dc > a.stats.max_cycle_cpu_ns) a.stats.max_cycle_cpu_ns = dc;
    if (dc > a.period_ns) ++a.stats.missed_deadlines_cpu;
    const int64_t f0 = now_ns();
    a.app->background();
    const int64_t df = now_ns() - f0;
    if (df > a.stats.max_fit_ns) a.stats.max_fit_ns = df;
  }
  return nullptr;
}

constexpr size_t kLoopStackBytes = size_t(1) << 20;
constexpr unsigned char kPaint = 0xA5;
alignas(4096) unsigned char g_loop_stack[kLoopStackBytes];

// The deepest the loop went below its entry: the lowest byte no longer
// holding the paint (the stack grows down from the buffer's top, where
// glibc keeps the thread's descriptor and TLS, above the entry).
size_t stack_used_bytes(uintptr_t entry_sp) {
  size_t k = 0;
  while (k < kLoopStackBytes && g_loop_stack[k] == kPaint) ++k;
  const uintptr_t lowest = reinterpret_cast<uintptr_t>(g_loop_stack) + k;
  return entry_sp > lowest ? size_t(entry_sp - lowest) : 0;
}

bool write_summary(const std::string& path, NavApp& app, unsigned frames, const LoopStats& st, size_t stack_bytes) {
  const std::string tmp = path + ".partial";
  FILE* f = std::fopen(tmp.c_str(), "w");
  if (!f) return false;
  const auto& pl = app.pipeline();
  std::fprintf(f,
               "{\"samples\": %u, \"frames\": %u, \"fits_applied\": %u, \"late_fits\": %u, "
               "\"missed_deadlines\": %u, \"max_cycle_us\": %.1f, \"missed_deadlines_cpu\": %u, "
               "\"max_cycle_cpu_us\": %.1f, \"max_fit_us\": %.1f, \"max_stack_bytes\": %zu, "
               "\"fault_flags\": %u, \"feet\": {",
               app.samples(), frames, app.health().fits_applied, app.health().late_fits, st.missed_deadlines,
               double(st.max_cycle_ns) * 1e-3, st.missed_deadlines_cpu, double(st.max_cycle_cpu_ns) * 1e-3,
               double(st.max_fit_ns) * 1e-3, stack_bytes,
               unsigned(app.health().fault_flags));
  const char* names[kFootCount] = {"left", "right"};
  for (int i = 0; i < kFootCount; ++i) {
    const SampleScreenCounters& c = pl.screen(i).counters();
    std::fprintf(f,
                 "%s\"%s\": {\"screen\": {\"non_finite\": %u, \"beyond_full_scale\": %u, \"repeated_time\": %u, "
                 "\"time_backwards\": %u, \"time_jumps\": %u, \"time_rebases\": %u, \"mag_rejected\": %u}, "
                 "\"numeric_resets\": %u, \"non_finite_outputs\": %u, \"gaps\": %u}",
                 i ? ", " : "", names[i], c.non_finite, c.beyond_full_scale, c.repeated_time, c.time_backwards,
                 c.time_jumps, c.time_rebases, c.mag_rejected, pl.numeric_resets(i), pl.non_finite_outputs(i),
                 pl.foot(i).counters().gaps);
  }
  const RelPoseCounters& fc = pl.corrector().counters();
  std::fprintf(f,
               "}, \"fits\": {\"ran\": %u, \"applied\": %u, \"rejected_by_fit\": %u, \"rejected_by_gate\": %u, "
               "\"rejected_by_size\": %u, \"late\": %u, \"busy\": %u, \"searched\": %u, \"feet_replaced\": %u, "
               "\"status\": [%u, %u, %u, %u, %u, %u]}",
               fc.fits, fc.applied, fc.rejected_fit, fc.rejected_gate, fc.rejected_size, fc.late, fc.busy, fc.searched,
               pl.feet_replaced(),
               fc.by_status[0], fc.by_status[1], fc.by_status[2], fc.by_status[3], fc.by_status[4],
               fc.by_status[5]);
  std::fputs("}\n", f);
  const bool ok = std::fclose(f) == 0;
  if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return false;
  }
  return true;
}

}  // namespace

// Static: the pipeline is large, and the MCU keeps it in .bss the same way.
alignas(NavApp) static unsigned char g_app_storage[sizeof(NavApp)];

int main(int argc, char** argv) {
  const PosixOptions o = parse_options(argc, argv);
  FILE* in = o.input == "-" ? stdin : std::fopen(o.input.c_str(), "rb");
  if (!in) die(o.input + ": cannot open (" + std::strerror(errno) + ")", 1);
  uint8_t hb[SilHeader::kBytes];
  SilHeader h;
  if (std::fread(hb, 1, sizeof hb, in) != sizeof hb || !decode_sil_header(hb, sizeof hb, h))
    die(o.input + ": not a SIL stream (bad header)", 1);
  const std::string tmp = o.output.empty() || o.output == "-" ? "" : o.output + ".partial";
  FILE* log = o.output == "-" ? stdout : (tmp.empty() ? nullptr : std::fopen(tmp.c_str(), "w"));
  if (!tmp.empty() && !log) die(tmp + ": cannot open (" + std::strerror(errno) + ")", 1);
  const int can_fd = o.socketcan.empty() ? -1 : open_socketcan(o.socketcan);

  FileReader reader(in);
  LogSink sink(log, o.iface, can_fd);
  static SilSensorSource source(&reader, static_cast<uint32_t>(1e6f / h.rate_hz + 0.5f), &sink);
  PipelineConfig<float> cfg = sil_pipeline_config(h);
  SensorIo::configure_screen(cfg);
  cfg.relpose.fit_in_step = false;  // background() runs it, as on the MCU
  AppOptions opt;
  opt.node = static_cast<uint8_t>(o.node);
  opt.hardware_id = o.hardware_id >= 0 ? static_cast<uint32_t>(o.hardware_id) : 0x4D530000u + static_cast<uint32_t>(o.node);
  opt.sample_rate_hz = h.rate_hz;
  if (!o.calibration.empty()) opt.calibration_crc = calibration_crc(o.calibration);
  NavApp* app = new (g_app_storage) NavApp(cfg, opt, &source);
  app->set_fault(source.init());
  LoopArgs loop{app, &reader, int64_t(1e9 / double(h.rate_hz) + 0.5), LoopStats()};
  std::memset(g_loop_stack, kPaint, sizeof g_loop_stack);
  pthread_attr_t attr;
  pthread_t thread;
  if (pthread_attr_init(&attr) != 0 || pthread_attr_setstack(&attr, g_loop_stack, sizeof g_loop_stack) != 0 ||
      pthread_create(&thread, &attr, app_loop, &loop) != 0 || pthread_join(thread, nullptr) != 0)
    die("cannot run the app loop on its thread", 1);
  pthread_attr_destroy(&attr);
  const size_t stack_bytes = stack_used_bytes(loop.stats.entry_sp);
  if (in != stdin) std::fclose(in);
  if (can_fd >= 0) ::close(can_fd);
  bool ok = !source.stream_error() && !sink.write_error_;
  if (log && log != stdout) {
    ok = (std::fclose(log) == 0) && ok;
    if (ok && std::rename(tmp.c_str(), o.output.c_str()) != 0) ok = false;
    if (!ok) std::remove(tmp.c_str());
  }
  if (!o.summary_json.empty() && !write_summary(o.summary_json, *app, app->frames_sent(), loop.stats, stack_bytes)) {
    std::fprintf(stderr, "magstride-fw-posix: %s: cannot write the summary\n", o.summary_json.c_str());
    ok = false;
  }
  if (!o.quiet) {
    const auto& L = app->pipeline().foot(kLeftFoot).state().pos_n_m;
    const auto& R = app->pipeline().foot(kRightFoot).state().pos_n_m;
    std::fprintf(stderr,
                 "magstride-fw-posix: %u samples, %u frames, fits applied %u of %u (searched %u), late %u; "
                 "end left [%.4f %.4f %.4f] right [%.4f %.4f %.4f] m; cycle max %.0f us, missed %u, "
                 "stack %zu bytes%s\n",
                 app->samples(), app->frames_sent(), app->health().fits_applied, app->pipeline().corrector().counters().fits,
                 app->pipeline().corrector().counters().searched, app->health().late_fits, double(L.x()),
                 double(L.y()), double(L.z()), double(R.x()), double(R.y()), double(R.z()),
                 double(loop.stats.max_cycle_ns) * 1e-3, loop.stats.missed_deadlines, stack_bytes,
                 ok ? "" : " (INPUT OR OUTPUT ERROR)");
  }
  return ok ? 0 : 1;
}
