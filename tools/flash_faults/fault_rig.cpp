#include "tools/flash_faults/fault_rig.h"

#include <sodium.h>

#include <algorithm>
#include <cstring>
#include <random>

#include "common/field/calibration_blob.h"
#include "firmware/bootloader/signing_public_key.h"

namespace magstride::faults {

// ---- the bus

void SimBus::advance_us(uint64_t us) {
  const uint64_t target = now_us_ + us + owed_us_;
  owed_us_ = 0;
  // poll() at every millisecond boundary crossed, as the port's 10 ms tick
  // would at a finer grain.
  for (uint64_t ms = now_us_ / 1000u + 1u; ms * 1000u <= target; ++ms) {
    now_us_ = ms * 1000u;
    if (boot_ && !flash_.dead()) boot_->poll(static_cast<uint32_t>(ms));
  }
  now_us_ = target;
}

bool SimBus::send(const CanFrame& frame) {
  const uint64_t n = frames_++;
  if (frame.id == boot::boot_can_id(boot::kTypeData, kNode)) data_frames_.push_back(n);
  advance_us(frame_us());
  if (lost(n) || boot_ == nullptr || flash_.dead()) return true;  // sent; nobody hears it
  CanFrame f = frame;
  if (n == faults_.corrupt_frame) f.data[faults_.corrupt_byte] ^= static_cast<uint8_t>(1u << faults_.corrupt_bit);
  boot::Request r;
  if (boot::decode_request(f, kNode, &r)) flash_.set_phase(static_cast<int>(r.op));
  boot_->on_frame(f, now_ms());
  return true;
}

bool SimBus::from_boot(const CanFrame& f) {
  const uint64_t n = frames_++;
  owed_us_ += frame_us();  // on the wire after the boot's call returns
  if (!lost(n) && !flash_.dead()) to_host_.push_back(f);
  return true;
}

bool SimBus::receive(CanFrame* out, uint32_t timeout_ms) {
  for (uint32_t waited = 0;; ++waited) {
    if (!to_host_.empty()) {
      *out = to_host_.front();
      to_host_.pop_front();
      return true;
    }
    if (waited >= timeout_ms) return false;
    advance_us(1000u);
  }
}

// ---- the rig

Rig::Rig(const std::vector<uint8_t>& flash_bytes, uint32_t bitrate) : flash(boot::kBoardLayout), bus(flash, bitrate) {
  flash.bytes() = flash_bytes;
}

BootDecision Rig::reset(bool boot_select) {
  flash.revive();
  bus.attach(nullptr);
  bus.clear_queue();
  flash.set_phase(kPhaseReset);
  bl = std::make_unique<Bootloader>(flash, bus.boot_can(),
                                    boot::BootConfig{kNode, kHardwareId, boot::kSigningPublicKey});
  bus.attach(bl.get());
  return bl->at_reset(boot_select, bus.now_ms());
}

ClientRun run_client(Rig& rig, const std::vector<uint8_t>& image) {
  ClientRun run;
  boot::BootClient client(kNode, rig.bus);
  boot::Hello hello;
  run.step = client.wait_for_hello(2000, &hello);
  if (!run.step.ok()) return run;
  run.step = client.flash_image(image.data(), static_cast<uint32_t>(image.size()), nullptr, nullptr, &run.resumed_from);
  run.ok = run.step.ok();
  return run;
}

// ---- images

std::vector<uint8_t> make_image(const ImageSpec& s, const std::vector<uint8_t>& secret_key) {
  std::vector<uint8_t> img(image::kHeaderBytes + s.payload_bytes);
  std::mt19937_64 rng(s.seed);
  for (uint32_t i = 0; i < s.payload_bytes; ++i) img[image::kHeaderBytes + i] = static_cast<uint8_t>(rng());
  image::Header h;
  h.hardware_id = s.hardware_id;
  h.target = static_cast<uint8_t>(boot::ImageTarget::kApplication);
  h.version[0] = s.major;
  h.payload_bytes = s.payload_bytes;
  h.payload_crc32 = crc32_ieee(img.data() + image::kHeaderBytes, s.payload_bytes);
  crypto_hash_sha256(h.payload_sha256, img.data() + image::kHeaderBytes, s.payload_bytes);
  image::write_header(h, img.data());
  crypto_sign_ed25519_detached(img.data() + image::kSignatureOffset, nullptr, img.data(), image::kSignedBytes,
                               secret_key.data());
  return img;
}

bool slot_holds(const SimFlash& flash, const std::vector<uint8_t>& image) {
  const auto at = flash.bytes().begin() + flash.layout().application.offset;
  return std::equal(image.begin(), image.end(), at);
}

}  // namespace magstride::faults
