#include "firmware/bootloader/image_check.h"

#include <sodium.h>

namespace magstride::boot {
namespace {

constexpr uint32_t kReadChunkBytes = 256;  // stack buffer for streaming the payload

bool same_bytes(const uint8_t* a, const uint8_t* b, uint32_t n) {
  uint8_t diff = 0;
  for (uint32_t i = 0; i < n; ++i) diff = static_cast<uint8_t>(diff | (a[i] ^ b[i]));
  return diff == 0;
}

BootStatus check_layout(const uint8_t* raw, const Region& region, const ImageExpect& expect, image::Header* h) {
  if (image::read_header(raw, h) != image::HeaderCheck::kOk) return BootStatus::kBadHeader;
  if (h->target != static_cast<uint8_t>(expect.target)) return BootStatus::kBadHeader;
  if (h->payload_bytes > region.bytes - image::kHeaderBytes) return BootStatus::kBadHeader;
  const uint32_t total = image::kHeaderBytes + h->payload_bytes;
  if (expect.image_bytes != 0 && total != expect.image_bytes) return BootStatus::kBadHeader;
  if (h->hardware_id != expect.hardware_id) return BootStatus::kWrongHardware;
  return BootStatus::kOk;
}

}  // namespace

bool flash_sha256(BootFlash& flash, uint32_t offset, uint32_t n, uint8_t digest[image::kDigestBytes]) {
  crypto_hash_sha256_state state;
  crypto_hash_sha256_init(&state);
  uint8_t chunk[kReadChunkBytes];
  for (uint32_t done = 0; done < n;) {
    const uint32_t len = n - done < kReadChunkBytes ? n - done : kReadChunkBytes;
    if (!flash.read(offset + done, chunk, len)) return false;
    crypto_hash_sha256_update(&state, chunk, len);
    done += len;
  }
  crypto_hash_sha256_final(&state, digest);
  return true;
}

BootStatus check_image(BootFlash& flash, const Region& region, const ImageExpect& expect, image::Header* header) {
  if (region.bytes < image::kHeaderBytes || expect.public_key == nullptr) return BootStatus::kBadHeader;
  uint8_t raw[image::kHeaderBytes];
  if (!flash.read(region.offset, raw, image::kHeaderBytes)) return BootStatus::kFlashError;
  image::Header h;
  const BootStatus layout = check_layout(raw, region, expect, &h);
  if (layout != BootStatus::kOk) return layout;
  uint8_t digest[image::kDigestBytes];
  if (!flash_sha256(flash, region.offset + image::kHeaderBytes, h.payload_bytes, digest)) return BootStatus::kFlashError;
  if (!same_bytes(digest, h.payload_sha256, image::kDigestBytes)) return BootStatus::kDigestMismatch;
  if (crypto_sign_ed25519_verify_detached(h.signature, raw, image::kSignedBytes, expect.public_key) != 0) {
    return BootStatus::kBadSignature;
  }
  if (header != nullptr) *header = h;
  return BootStatus::kOk;
}

}  // namespace magstride::boot
