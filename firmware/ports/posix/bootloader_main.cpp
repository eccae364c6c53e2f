// magstride-boot-posix: the bootloader's logic (firmware/bootloader/) as a
// Linux process. The flash is a file (FileFlash, laid out as kPosixLayout),
// CAN a raw SocketCAN socket filtered on this node's request and data frames
// (types 16 and 17), the clock CLOCK_MONOTONIC; poll() wakes at least every
// 10 ms to run Bootloader::poll (hellos, the segment gap timeout).
//
// Starting the application: the application slot's payload (checked by the
// logic, and its SHA-256 checked again on the bytes written) goes to
// FLASH.app (mode 755, written to a temporary file and renamed), the valid
// calibration's payload to FLASH.cal, and the process execs
//   FLASH.app ARGS... [--calibration FLASH.cal]
// An exec that fails sends the boot back to waiting (reason kStartFailed).
//
// A host process: exceptions (CLI11) are fine here; the logic it links keeps
// the embedded rules. Exit 0 after --help, 2 on bad usage, 1 when the flash or
// the socket cannot be opened.
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sodium.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "common/protocol/boot_protocol.h"
#include "common/protocol/firmware_image.h"
#include "firmware/bootloader/bootloader.h"
#include "firmware/bootloader/file_flash.h"
#include "firmware/bootloader/image_check.h"
#include "firmware/bootloader/signing_public_key.h"
#include "firmware/ports/posix/socketcan.h"

namespace {

using namespace magstride;
using namespace magstride::boot;

constexpr int kTickMs = 10;

[[noreturn]] void die(const std::string& m, int code = 2) {
  std::fprintf(stderr, "magstride-boot-posix: %s\n", m.c_str());
  std::exit(code);
}
void note(const std::string& m) { std::fprintf(stderr, "magstride-boot-posix: %s\n", m.c_str()); }

struct Options {
  std::string flash, socketcan, public_key;  // empty: the compiled-in key
  long node = 1;
  long long hardware_id = -1;  // < 0: 0x4D530000 + node, as magstride-fw-posix
  bool boot_select = false;
  std::vector<std::string> app_args;
};

Options parse_options(int argc, char** argv) {
  CLI::App app{
      "The CAN bootloader as a Linux process: flash in a file, CAN on SocketCAN.\n"
      "Starts the installed application (FLASH.app ARGS...) when it is valid and\n"
      "--boot-select is not given; otherwise waits for an update (magstride flash).",
      "magstride-boot-posix"};
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  Options o;
  app.add_option("--flash", o.flash, "the flash file (created erased when missing)")->type_name("FILE")->required();
  app.add_option("--socketcan", o.socketcan, "SocketCAN interface (e.g. vcan0)")->type_name("IFACE")->required();
  app.add_option("--node", o.node, "CAN node id, 0..63 (default 1)")
      ->type_name("N")
      ->check(CLI::Range(0L, long(can::kNodeCount - 1)));
  app.add_option("--hardware-id", o.hardware_id, "this board's id (default 0x4D530000 + node)")
      ->type_name("X")
      ->check(CLI::Range(0LL, 0xFFFFFFFFLL).description("32-bit"));
  app.add_option("--public-key", o.public_key, "Ed25519 public key file, 64 hex digits (default: the key\ncompiled in, MAGSTRIDE_SIGNING_PUBLIC_KEY)")->type_name("FILE");
  app.add_flag("--boot-select", o.boot_select, "the BOOT line is asserted at reset: wait, do not start");
  app.add_option("args", o.app_args, "after --: the application's arguments")->type_name("ARGS");
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {
    std::exit(app.exit(e));
  } catch (const CLI::ParseError& e) {
    die(std::string(e.what()) + " (see --help)");
  }
  if (o.hardware_id < 0) o.hardware_id = 0x4D530000LL + o.node;
  return o;
}

// libsodium's decoder: every character a hex digit (strtoul would take a
// sign or a space), exactly 32 bytes.
bool parse_hex_key(const std::string& hex, uint8_t key[image::kPublicKeyBytes]) {
  size_t n = 0;
  const char* end = nullptr;
  return sodium_hex2bin(key, image::kPublicKeyBytes, hex.c_str(), hex.size(), nullptr, &n, &end) == 0 &&
         n == image::kPublicKeyBytes && end == hex.c_str() + hex.size();
}

// Reads a key file; dies naming the file and what is wrong with it.
void read_public_key(const std::string& path, uint8_t key[image::kPublicKeyBytes]) {
  std::ifstream in(path);
  if (!in) die("--public-key " + path + ": " + std::strerror(errno), 1);
  std::string hex;
  if (!(in >> hex) || hex.size() != 2 * image::kPublicKeyBytes || !parse_hex_key(hex, key)) {
    die("--public-key " + path + ": not 64 hex digits", 1);
  }
}

uint32_t now_ms() {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<uint32_t>(static_cast<uint64_t>(ts.tv_sec) * 1000u + static_cast<uint64_t>(ts.tv_nsec) / 1000000u);
}

// A raw socket that only hears this node's BootRequest and BootData frames
// (standard, not remote: the filter's mask includes both flags).
int open_can(const std::string& iface, int node) {
  struct can_filter filters[2];
  const int types[2] = {kTypeRequest, kTypeData};
  for (int i = 0; i < 2; ++i) {
    filters[i].can_id = boot_can_id(types[i], node);
    filters[i].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
  }
  std::string error;
  const int fd = posix::open_socketcan(iface, filters, 2, &error);
  if (fd < 0) die(error, 1);
  return fd;
}

// Not open (fd < 0) until the boot waits: an application that starts at
// reset starts without the bus.
class SocketCan final : public BootCan {
 public:
  void set_fd(int fd) { fd_ = fd; }
  int fd() const { return fd_; }
  bool send(const CanFrame& f) override {
    if (fd_ < 0) return false;
    struct can_frame c;
    std::memset(&c, 0, sizeof c);
    c.can_id = f.id & CAN_SFF_MASK;
    c.can_dlc = f.len;
    std::memcpy(c.data, f.data, 8);
    // A full transmit queue drops the frame: the host times out and asks again.
    return ::write(fd_, &c, sizeof c) == static_cast<ssize_t>(sizeof c);
  }

 private:
  int fd_ = -1;
};

bool to_frame(const struct can_frame& c, CanFrame* f) {
  if (c.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) return false;
  f->id = c.can_id & CAN_SFF_MASK;
  f->len = c.can_dlc;
  f->flags = 0;
  std::memcpy(f->data, c.data, 8);
  return true;
}

// The payload of the image at region (its header already checked) into
// path, atomically, with its digest checked again on the bytes written.
bool write_payload(FileFlash& flash, const Region& region, const image::Header& h, const std::string& path,
                   mode_t mode) {
  std::vector<uint8_t> payload(h.payload_bytes);
  if (!flash.read(region.offset + image::kHeaderBytes, payload.data(), h.payload_bytes)) return false;
  uint8_t digest[image::kDigestBytes];
  crypto_hash_sha256(digest, payload.data(), payload.size());
  if (std::memcmp(digest, h.payload_sha256, sizeof digest) != 0) {
    note(path + ": the payload changed since it was checked; not started");
    return false;
  }
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, mode);
  if (fd < 0) return false;
  const bool ok = ::write(fd, payload.data(), payload.size()) == static_cast<ssize_t>(payload.size()) &&
                  ::fchmod(fd, mode) == 0 && ::fsync(fd) == 0;
  ::close(fd);
  if (!ok || ::rename(tmp.c_str(), path.c_str()) != 0) {
    ::unlink(tmp.c_str());
    return false;
  }
  return true;
}

// Returns only when the application could not be started.
void start_application(FileFlash& flash, const Bootloader& bl, const Options& o, int can_fd) {
  const std::string app_path = o.flash + ".app", cal_path = o.flash + ".cal";
  if (!bl.application_valid() ||
      !write_payload(flash, flash.layout().application, bl.application_header(), app_path, 0755)) {
    note("cannot write " + app_path);
    return;
  }
  std::vector<std::string> args{app_path};
  args.insert(args.end(), o.app_args.begin(), o.app_args.end());
  if (bl.calibration_valid() && write_payload(flash, flash.layout().calibration, bl.calibration_header(), cal_path, 0644)) {
    args.push_back("--calibration");
    args.push_back(cal_path);
  }
  const uint8_t* v = bl.application_header().version;
  note("starting " + app_path + " (version " + std::to_string(v[0]) + "." + std::to_string(v[1]) + "." +
       std::to_string(v[2]) + ")");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  if (can_fd >= 0) ::close(can_fd);
  ::execv(app_path.c_str(), argv.data());
  note("exec " + app_path + ": " + std::strerror(errno));
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse_options(argc, argv);
  if (sodium_init() < 0) die("libsodium failed to initialise", 1);
  uint8_t key[image::kPublicKeyBytes];
  std::memcpy(key, kSigningPublicKey, sizeof key);
  if (!o.public_key.empty()) read_public_key(o.public_key, key);
  FileFlash flash(kPosixLayout);
  std::string error;
  if (!flash.open(o.flash, &error)) die(error, 1);
  const int node = static_cast<int>(o.node);
  SocketCan can;
  const BootConfig config{node, static_cast<uint32_t>(o.hardware_id), key};
  Bootloader bl(flash, can, config);
  const bool start = bl.at_reset(o.boot_select, now_ms()) == BootDecision::kStartApplication;
  if (start) start_application(flash, bl, o, -1);  // returns only when the exec failed
  can.set_fd(open_can(o.socketcan, node));
  if (start) {
    bl.start_failed(now_ms());
  } else {
    bl.say_hello(now_ms());  // the one at_reset sent had no bus yet
  }
  note(std::string("waiting for an update (node ") + std::to_string(o.node) + ", application " +
       (bl.application_valid() ? "valid" : "none") + (bl.install_resumed() ? ", a cut install finished" : "") + ")");
  for (;;) {
    struct pollfd p{can.fd(), POLLIN, 0};
    const int r = ::poll(&p, 1, kTickMs);
    if (r < 0 && errno != EINTR) die("poll: " + std::string(std::strerror(errno)), 1);
    struct can_frame c;
    while (r > 0 && ::recv(can.fd(), &c, sizeof c, MSG_DONTWAIT) == static_cast<ssize_t>(sizeof c)) {
      CanFrame f;
      if (to_frame(c, &f)) bl.on_frame(f, now_ms());
    }
    bl.poll(now_ms());
    if (bl.start_requested()) {
      start_application(flash, bl, o, can.fd());
      can.set_fd(open_can(o.socketcan, node));  // the exec failed: wait again
      bl.start_failed(now_ms());
    }
  }
}
