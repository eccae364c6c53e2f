// tools/flash-faults' bench: the real Bootloader on a simulated NOR flash
// (SimFlash, which a power cut stops mid-operation) and the real BootClient
// over a simulated bus (SimBus) that can be cut or corrupt a frame, on a
// simulated clock: every frame takes its worst-case time on the wire, the
// boot's poll() runs each simulated millisecond, and a client's timeout
// passes in no wall time. The boot's own processing time is not simulated.
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "common/protocol/boot_client.h"
#include "common/protocol/firmware_image.h"
#include "firmware/bootloader/bootloader.h"
#include "firmware/bootloader/sim_flash.h"

namespace magstride::faults {

using boot::BootDecision;
using boot::Bootloader;
using boot::SimFlash;

constexpr int kNode = 7;
constexpr uint32_t kHardwareId = 0x4D530007u;
// A classic 8-byte standard frame, worst-case bit stuffing (135 bits,
// can_protocol.h), plus the 3-bit interframe space.
constexpr uint32_t kBitsPerFrame = static_cast<uint32_t>(can::worst_case_frame_bits(8, false)) + 3u;
static_assert(kBitsPerFrame == 138u, "135-bit worst-case frame + intermission");
constexpr int kPhaseReset = 0;  // SimFlash phases: 0 at reset, else the request's opcode

struct BusFaults {
  uint64_t cut_from_frame = UINT64_MAX;  // frames (either way) from this one on are lost
  uint64_t corrupt_frame = UINT64_MAX;   // this host frame has one data bit flipped
  int corrupt_byte = 1, corrupt_bit = 0;
};

class SimBus final : public boot::BootLink {
 public:
  SimBus(SimFlash& flash, uint32_t bitrate) : flash_(flash), boot_side_(*this), bitrate_(bitrate) {}

  void attach(Bootloader* bl) { boot_ = bl; }
  void set_faults(const BusFaults& f) { faults_ = f; }
  boot::BootCan& boot_can() { return boot_side_; }

  bool send(const CanFrame& f) override;
  bool receive(CanFrame* out, uint32_t timeout_ms) override;
  uint32_t now_ms() override { return static_cast<uint32_t>(now_us_ / 1000u); }

  uint64_t frames() const { return frames_; }  // both ways
  const std::vector<uint64_t>& data_frames() const { return data_frames_; }  // which were the host's BootData
  uint64_t now_us() const { return now_us_; }
  void clear_queue() { to_host_.clear(); }

 private:
  struct BootSide final : boot::BootCan {
    explicit BootSide(SimBus& b) : bus(b) {}
    bool send(const CanFrame& f) override { return bus.from_boot(f); }
    SimBus& bus;
  };
  bool from_boot(const CanFrame& f);
  bool lost(uint64_t frame) const { return frame >= faults_.cut_from_frame; }
  void advance_us(uint64_t us);
  uint64_t frame_us() const { return (uint64_t{kBitsPerFrame} * 1000000u + bitrate_ - 1) / bitrate_; }

  SimFlash& flash_;
  BootSide boot_side_;
  Bootloader* boot_ = nullptr;
  BusFaults faults_;
  uint32_t bitrate_;
  uint64_t now_us_ = 0, frames_ = 0, owed_us_ = 0;
  std::deque<CanFrame> to_host_;
  std::vector<uint64_t> data_frames_;
};

// One boot on one bus: the flash survives resets, the Bootloader does not.
struct Rig {
  Rig(const std::vector<uint8_t>& flash_bytes, uint32_t bitrate);
  BootDecision reset(bool boot_select);
  SimFlash flash;
  SimBus bus;
  std::unique_ptr<Bootloader> bl;
};

struct ClientRun {
  bool ok = false;
  boot::StepResult step;
  uint32_t resumed_from = 0;
};
// wait_for_hello, then flash_image (begin, segments, verify, install).
ClientRun run_client(Rig& rig, const std::vector<uint8_t>& image);

// A signed application image (dev key): header + payload of seeded bytes.
struct ImageSpec {
  uint32_t payload_bytes = 10000;
  uint8_t major = 1;
  uint32_t hardware_id = kHardwareId;
  uint64_t seed = 1;
};
std::vector<uint8_t> make_image(const ImageSpec& s, const std::vector<uint8_t>& secret_key);

bool slot_holds(const SimFlash& flash, const std::vector<uint8_t>& image);

}  // namespace magstride::faults
