// magstride flash: puts a signed image (and optionally a calibration image)
// into one boot on a CAN bus through its bootloader (common/protocol/
// boot_client.h has the protocol steps): checks the image locally (header,
// digest, signature), drives RESET and BOOT through libgpiod, waits for the
// bootloader's hello, checks the hardware id and refuses a downgrade,
// transfers with a progress bar, verifies and installs, then starts the
// application and waits for its Identity frames.
#include <time.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "common/protocol/boot_client.h"
#include "common/protocol/can_protocol.h"
#include "host/magstride/commands.h"
#include "host/magstride/flash_gpio.h"
#include "host/magstride/flash_image.h"
#include "host/magstride/flash_link.h"

namespace magstride::cli {

namespace {

using namespace magstride::flash;

struct Options {
  std::string image, iface, calibration, gpiochip, reset, boot, public_key, hardware_id;
  std::vector<int> nodes;
  bool active_low = false, allow_downgrade = false, dry_run = false, progress = false;
  double timeout_s = 5;
};

constexpr const char* kProg = "magstride flash";

double mono_s() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return double(ts.tv_sec) + double(ts.tv_nsec) * 1e-9;
}

std::string seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", s);
  return buf;
}

int fail(int status, const std::string& msg) {
  std::fprintf(stderr, "%s: %s\n", kProg, msg.c_str());
  return status;
}

// The progress display: a bar redrawn in place on a terminal (or with
// --progress), else a plain line every 5 s and at the end.
struct Progress {
  const char* what = "";
  bool bar = false;
  double start_s = 0, last_line_s = 0;
  uint32_t first_bytes = 0;
  bool started = false;

  static void on(void* ctx, uint32_t done, uint32_t total) { static_cast<Progress*>(ctx)->show(done, total); }

  void show(uint32_t done, uint32_t total) {
    const double now = mono_s();
    if (!started) {
      started = true;
      start_s = last_line_s = now;
      first_bytes = done;  // a resumed transfer: the rate counts this run's bytes
    }
    const double dt = now - start_s;
    const double rate = dt > 0 ? double(done - first_bytes) / dt : 0;
    const double left_s = rate > 0 ? double(total - done) / rate : -1;
    char eta[32];
    if (left_s < 0) std::snprintf(eta, sizeof eta, "--:--");
    else std::snprintf(eta, sizeof eta, "%d:%02d", int(left_s) / 60, int(left_s) % 60);
    const double frac = total ? double(done) / total : 1.0;
    if (bar) {
      char cells[31];
      const int filled = int(frac * 30 + 0.5);
      for (int i = 0; i < 30; ++i) cells[i] = i < filled ? '#' : '.';
      cells[30] = 0;
      std::fprintf(stderr, "\r%s [%s] %3.0f%% %u/%u B  %.1f KiB/s  %s left\033[K", what, cells, frac * 100, done,
                   total, rate / 1024, eta);
      if (done >= total) std::fprintf(stderr, "\n");
    } else if (now - last_line_s >= 5 || done >= total || done == first_bytes) {
      std::fprintf(stderr, "%s: %s %u/%u bytes (%.0f%%), %.1f KiB/s, %s left\n", kProg, what, done, total, frac * 100,
                   rate / 1024, eta);
      last_line_s = now;
    }
    std::fflush(stderr);
  }
};

const char* boot_status_text(boot::BootStatus s) {
  switch (s) {
    case boot::BootStatus::kBadRequest: return "a request out of order or with bad fields";
    case boot::BootStatus::kBadTarget: return "the boot has no slot for this target";
    case boot::BootStatus::kTooLarge: return "the image does not fit the boot's slot";
    case boot::BootStatus::kCrcMismatch: return "a segment arrived damaged";
    case boot::BootStatus::kMissingData: return "data frames went missing";
    case boot::BootStatus::kFlashError: return "the boot's flash failed to erase, program or read back";
    case boot::BootStatus::kBadHeader: return "the boot rejects the image header";
    case boot::BootStatus::kWrongHardware: return "the image is for another board";
    case boot::BootStatus::kDigestMismatch: return "the staged payload's SHA-256 differs";
    case boot::BootStatus::kBadSignature: return "the signature does not verify with the boot's key";
    case boot::BootStatus::kNotComplete: return "the staged image is incomplete";
    case boot::BootStatus::kNoValidImage: return "no valid application to start";
    default: return "ok";
  }
}

// The exit status for a failed step, and the message.
int step_failure(const boot::StepResult& s, const std::string& what) {
  const char* op_names[] = {"", "query", "begin", "segment", "verify", "install", "start"};
  const char* op = op_names[static_cast<int>(s.op) < 7 ? static_cast<int>(s.op) : 0];
  std::string msg = what + ": " + op + ": " + s.detail;
  if (s.status == boot::StepStatus::kBootError)
    msg += std::string(" (") + boot::boot_status_name(s.boot) + ": " + boot_status_text(s.boot) + ")";
  if (s.op == boot::Opcode::kSegment) msg += " at offset " + std::to_string(s.offset);
  if (s.status == boot::StepStatus::kTimeout) return fail(kExitTransferTimeout, msg);
  if (s.status == boot::StepStatus::kLinkError) return fail(kExitIo, msg);
  if (s.status != boot::StepStatus::kBootError) return fail(kExitBootRefused, msg);
  switch (s.boot) {
    case boot::BootStatus::kWrongHardware: return fail(kExitWrongHardware, msg);
    case boot::BootStatus::kBadSignature: return fail(kExitBadSignature, msg);
    case boot::BootStatus::kDigestMismatch: return fail(kExitDigestMismatch, msg);
    case boot::BootStatus::kBadHeader: return fail(kExitBadImage, msg);
    default: return fail(kExitBootRefused, msg);
  }
}

// Loads and checks one image; 0 or the exit status (message printed).
int load_checked(const std::string& path, boot::ImageTarget want, const std::vector<uint8_t>& key,
                 const Options& o, Image* img) {
  std::string err;
  int status = 0;
  if (!load_image(path, img, &status, &err)) return fail(status, err);
  if (want != boot::ImageTarget::kNone && img->header.target != static_cast<uint8_t>(want))
    return fail(kExitUsage, path + ": a " + (img->header.target == 1 ? "application" : "calibration") +
                                " image where a " + (want == boot::ImageTarget::kApplication ? "application" : "calibration") +
                                " image is expected");
  status = check_image(*img, key.data(), &err);
  if (status == kExitBadSignature) return fail(status, err + " (" + o.public_key + ")");
  if (status != kExitOk) return fail(status, err);
  if (!o.hardware_id.empty()) {
    uint32_t hw = 0;
    if (!parse_u32(o.hardware_id, &hw)) return fail(kExitUsage, "--hardware-id " + o.hardware_id + ": not a number");
    if (hw != img->header.hardware_id) {
      char msg[160];
      std::snprintf(msg, sizeof msg, ": for hardware 0x%08X, not 0x%08X", img->header.hardware_id, hw);
      return fail(kExitWrongHardware, path + msg);
    }
  }
  return 0;
}

void describe(const Image& img) {
  std::fprintf(stderr, "%s: %s: %s %s for hardware 0x%08X, %u payload bytes, CRC-32 0x%08X, signature ok\n", kProg,
               img.path.c_str(), img.header.target == 1 ? "application" : "calibration",
               version_text(img.header.version).c_str(), img.header.hardware_id, img.header.payload_bytes,
               img.header.payload_crc32);
}

// Waits for the application's Identity pages 0 and 2; prints them.
int wait_identity(SocketCanLink& link, int node, double timeout_s, const Image* app, const Image* cal) {
  const uint32_t start = link.now_ms();
  bool have0 = false, have2 = false;
  can::IdentitySignals id0, id2;
  const uint32_t timeout_ms = static_cast<uint32_t>(timeout_s * 1000);
  while (!(have0 && have2) && link.now_ms() - start < timeout_ms) {
    CanFrame f;
    if (!link.receive(&f, timeout_ms - (link.now_ms() - start))) continue;
    can::Message m;
    if (can::decode(f, &m) != can::FrameCheck::kOk || m.node != node || m.type != can::MsgType::kIdentity) continue;
    if (m.identity.page == 0) have0 = true, id0 = m.identity;
    if (m.identity.page == 2) have2 = true, id2 = m.identity;
  }
  if (!have0 || !have2)
    return fail(kExitNoIdentity, "node " + std::to_string(node) + ": flashed, but no Identity frame (pages 0 and 2) within " +
                                     seconds(timeout_s) + " s: the application did not start or report");
  const uint8_t v[3] = {id0.firmware_major, id0.firmware_minor, id0.firmware_patch};
  std::printf("node %d: application %s running (protocol %u), calibration CRC 0x%08X\n", node, version_text(v).c_str(),
              id0.protocol_version, id2.calibration_crc);
  if (app && std::memcmp(v, app->header.version, 3) != 0)
    std::fprintf(stderr, "%s: warning: the application reports %s, its image says %s\n", kProg,
                 version_text(v).c_str(), version_text(app->header.version).c_str());
  if (cal && id2.calibration_crc != cal->header.payload_crc32)
    std::fprintf(stderr, "%s: warning: the application reports calibration CRC 0x%08X, the image's is 0x%08X\n",
                 kProg, id2.calibration_crc, cal->header.payload_crc32);
  return kExitOk;
}

// Into the bootloader (GPIO) or find it waiting; checks the hardware id.
int reach_bootloader(boot::BootClient& c, BootLines* lines, const Options& o, const Image& img) {
  std::string err;
  if (lines && !lines->enter_bootloader(&err)) return fail(kExitIo, err);
  boot::Hello h;
  const boot::StepResult s = c.wait_for_hello(static_cast<uint32_t>(o.timeout_s * 1000), &h);
  const std::string who = "node " + std::to_string(c.node()) + " on " + o.iface;
  if (!s.ok()) {
    if (c.application_frames_seen() > 0 && !lines)
      return fail(kExitNoAnswer, who + ": the application is running, not the bootloader, and no GPIO lines were "
                                       "given: add --gpiochip CHIP --reset LINE --boot LINE to reset it into the bootloader");
    return fail(kExitNoAnswer, who + ": no bootloader hello within " + seconds(o.timeout_s) + " s (" + s.detail +
                                   (lines ? "; RESET was pulsed with BOOT held: check the wiring, --active-low and --node)"
                                          : "; without GPIO lines the boot must already wait in its bootloader)"));
  }
  std::fprintf(stderr, "%s: %s: bootloader (protocol %u, hardware 0x%08X, %s)\n", kProg, who.c_str(), h.version,
               h.hardware_id, h.reason == boot::WaitReason::kBootSelect ? "BOOT selected" :
               h.reason == boot::WaitReason::kNoValidApplication ? "no valid application" : "start failed");
  if (h.hardware_id != img.header.hardware_id) {
    char msg[200];
    std::snprintf(msg, sizeof msg, "%s: the boot is hardware 0x%08X, the image is for 0x%08X: refused", who.c_str(),
                  h.hardware_id, img.header.hardware_id);
    return fail(kExitWrongHardware, msg);
  }
  return 0;
}

int refuse_downgrade(boot::BootClient& c, const Options& o, const Image& img) {
  boot::Reply r;
  const boot::StepResult s = c.query(boot::QueryPage::kApplication, &r);
  if (!s.ok()) return step_failure(s, "node " + std::to_string(c.node()));
  const bool none = r.version[0] == 0xFF && r.version[1] == 0xFF && r.version[2] == 0xFF;
  std::fprintf(stderr, "%s: installed application: %s\n", kProg, none ? "none" : version_text(r.version).c_str());
  if (!none && image::version_less(img.header.version, r.version)) {
    if (!o.allow_downgrade)
      return fail(kExitDowngrade, img.path + ": version " + version_text(img.header.version) + " is older than the installed " +
                                      version_text(r.version) + ": refused (--allow-downgrade to force)");
    std::fprintf(stderr, "%s: downgrading %s -> %s (--allow-downgrade)\n", kProg, version_text(r.version).c_str(),
                 version_text(img.header.version).c_str());
  }
  return 0;
}

int transfer(boot::BootClient& c, const Image& img, const Options& o, const char* what) {
  Progress p;
  p.what = what;
  p.bar = o.progress || isatty(2);
  uint32_t resumed = 0;
  const double t0 = mono_s();
  const boot::StepResult s = c.flash_image(img.bytes.data(), static_cast<uint32_t>(img.bytes.size()), &Progress::on,
                                           &p, &resumed);
  if (p.bar && p.started && !s.ok()) std::fprintf(stderr, "\n");
  if (!s.ok()) return step_failure(s, img.path);
  std::fprintf(stderr, "%s: %s: %zu bytes%s in %.1f s (%u segments sent again), verified and installed\n", kProg,
               what, img.bytes.size(), resumed ? (" (resumed at " + std::to_string(resumed) + ")").c_str() : "",
               mono_s() - t0, s.retries);
  if (img.header.target != static_cast<uint8_t>(boot::ImageTarget::kCalibration)) return 0;
  // The boot's own word on the calibration slot now (query page 1).
  boot::Reply r;
  const boot::StepResult q = c.query(boot::QueryPage::kCalibration, &r);
  if (!q.ok()) return step_failure(q, img.path);
  std::fprintf(stderr, "%s: the boot's calibration: CRC-32 0x%08X\n", kProg, r.calibration_crc);
  if (r.calibration_crc != img.header.payload_crc32)
    return fail(kExitBootRefused, img.path + ": installed, but the boot reports another calibration CRC-32");
  return 0;
}

int run_flash(const Options& o) {
  if (o.nodes.size() > 1) return fail(kExitUsage, "--node: one boot at a time");
  const int node = o.nodes.empty() ? -1 : o.nodes.front();
  const bool gpio = !o.gpiochip.empty() || !o.reset.empty() || !o.boot.empty();
  if (gpio && (o.gpiochip.empty() || o.reset.empty() || o.boot.empty()))
    return fail(kExitUsage, "--gpiochip, --reset and --boot go together");
  if (!o.dry_run && (o.iface.empty() || node < 0)) return fail(kExitUsage, "--iface and --node are required (or --dry-run)");
  std::vector<uint8_t> key;
  std::string err;
  if (!read_key(o.public_key, image::kPublicKeyBytes, &key, &err)) return fail(kExitUsage, "--public-key " + err);
  Image app, cal;
  if (int s = load_checked(o.image, boot::ImageTarget::kNone, key, o, &app)) return s;
  describe(app);
  const bool with_cal = !o.calibration.empty();
  if (with_cal) {
    if (int s = load_checked(o.calibration, boot::ImageTarget::kCalibration, key, o, &cal)) return s;
    describe(cal);
    if (cal.header.hardware_id != app.header.hardware_id)
      return fail(kExitWrongHardware, o.calibration + ": for another hardware id than " + o.image);
  }
  if (o.dry_run) {
    std::fprintf(stderr, "%s: dry run: the image%s check%s (key %s)\n", kProg, with_cal ? "s" : "",
                 with_cal ? "" : "s", o.public_key.c_str());
    return kExitOk;
  }

  SocketCanLink link;
  if (!link.open(o.iface, node, &err)) return fail(kExitIo, err);
  std::unique_ptr<BootLines> lines;
  if (gpio) {
    lines = std::make_unique<BootLines>();
    if (!lines->open(o.gpiochip, o.reset, o.boot, o.active_low, &err)) return fail(kExitIo, err);
    std::fprintf(stderr, "%s: %s\n", kProg, lines->description().c_str());
  }
  boot::BootClient c(node, link);
  if (int s = reach_bootloader(c, lines.get(), o, app)) return s;
  const bool is_app = app.header.target == static_cast<uint8_t>(boot::ImageTarget::kApplication);
  if (is_app)
    if (int s = refuse_downgrade(c, o, app)) return s;
  if (int s = transfer(c, app, o, is_app ? "application" : "calibration")) return s;
  if (with_cal)
    if (int s = transfer(c, cal, o, "calibration")) return s;

  if (lines) {
    if (!lines->start_application(&err)) return fail(kExitIo, err);
  } else {
    const boot::StepResult s = c.start();
    if (!s.ok() && s.status != boot::StepStatus::kTimeout) return step_failure(s, "node " + std::to_string(node));
  }
  return wait_identity(link, node, o.timeout_s < 10 ? 10 : o.timeout_s, is_app ? &app : nullptr,
                       with_cal ? &cal : (is_app ? nullptr : &app));
}

}  // namespace

void add_flash(CLI::App& app, int* status) {
  auto o = std::make_shared<Options>();
  o->public_key = default_public_key_path();
  CLI::App* sub = app.add_subcommand("flash", "flash a signed image (and calibration) into one boot over CAN");
  sub->footer(
      "Checks IMAGE (header, payload CRC-32 and SHA-256, Ed25519 signature with --public-key), then:\n"
      "with GPIO lines holds BOOT asserted and pulses RESET (50 ms); waits for the bootloader's hello\n"
      "(without GPIO lines the boot must already wait in its bootloader); refuses another hardware id\n"
      "and an older application version; transfers (progress on stderr), verifies, installs; the\n"
      "calibration image the same way; then releases BOOT and pulses RESET (without GPIO: kStart) and\n"
      "waits for the application's Identity frames (version, calibration CRC; printed on stdout).\n"
      "Images come from `magstride sign`. Protocol: common/protocol/boot_client.h.\n"
      "Exit status:\n"
      "   0  flashed and the application reported (--dry-run: the images check)\n"
      "   2  bad usage, or an input file (image, key) cannot be read\n"
      "   3  I/O: the CAN interface or the GPIO chip/lines cannot be used\n"
      "  10  no answer: no bootloader hello from the node (its application may be running)\n"
      "  11  wrong hardware id (the boot's hello, --hardware-id, or the boot's verify)\n"
      "  12  bad signature (checked here, or by the boot with its own key)\n"
      "  13  digest mismatch (the payload's SHA-256, here or on the boot)\n"
      "  14  transfer timeout: the boot stopped answering\n"
      "  15  downgrade refused (--allow-downgrade)\n"
      "  16  not a valid image (header, sizes, target, payload CRC-32)\n"
      "  17  the boot refused otherwise (flash error, too large, ...)\n"
      "  18  flashed, but no Identity frame from the application");
  sub->add_option("image", o->image, "the signed image (application, or calibration alone)")
      ->required()
      ->check(CLI::ExistingFile)
      ->type_name("IMAGE");
  sub->add_option("--iface", o->iface, "CAN interface (can0, vcan0)")->type_name("IFACE");
  add_node_option(*sub, &o->nodes, "the boot's node id on the bus");
  sub->add_option("--calibration", o->calibration, "a signed calibration image to flash after IMAGE")
      ->check(CLI::ExistingFile)
      ->type_name("BLOB_IMAGE");
  sub->add_option("--gpiochip", o->gpiochip, "GPIO chip of the RESET and BOOT lines (name, number, path, label)")
      ->type_name("CHIP");
  sub->add_option("--reset", o->reset, "RESET line: name or offset")->type_name("LINE");
  sub->add_option("--boot", o->boot, "BOOT-select line: name or offset")->type_name("LINE");
  sub->add_flag("--active-low", o->active_low, "both lines are asserted low");
  sub->add_flag("--allow-downgrade", o->allow_downgrade, "flash an application older than the installed one");
  sub->add_option("--public-key", o->public_key, "the public key images must verify with")
      ->capture_default_str()
      ->type_name("FILE");
  sub->add_option("--hardware-id", o->hardware_id, "refuse images for another board id (0x... or decimal)")
      ->type_name("X");
  sub->add_flag("--dry-run", o->dry_run, "only check the images (no CAN, no GPIO)");
  sub->add_flag("--progress", o->progress, "draw the progress bar even when stderr is not a terminal");
  sub->add_option("--timeout", o->timeout_s, "seconds to wait for the hello (the Identity: at least 10)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber)
      ->type_name("S");
  sub->callback([o, status] { *status = run_flash(*o); });
}

}  // namespace magstride::cli
