// The check every image passes before the bootloader trusts it: before each
// jump to the application, before an install copies staging into a slot, and
// after the copy. In order (the first failure is the answer):
//
//   header     image::read_header on the region's first 512 bytes, and the
//              target the caller expects                     -> kBadHeader
//   size       header + payload fit the region (and equal the transfer's
//              image_bytes when the caller gives it)         -> kBadHeader
//   hardware   the header's hardware_id is this board's      -> kWrongHardware
//   digest     SHA-256 of the payload (libsodium's
//              crypto_hash_sha256, streamed from flash
//              through a 256-byte stack buffer)              -> kDigestMismatch
//   signature  Ed25519 over header bytes [0, 128) with the
//              configured public key (libsodium's
//              crypto_sign_ed25519_verify_detached)          -> kBadSignature
//   any read of the flash failing                            -> kFlashError
//
// The signature covers the digest, and so the payload. The caller's port has
// run sodium_init() when its libsodium needs it (the host's does for its CPU
// dispatch; SHA-256 and Ed25519 verify have no dispatch in 1.0.18).
#pragma once

#include <cstdint>

#include "common/protocol/boot_protocol.h"
#include "common/protocol/firmware_image.h"
#include "firmware/bootloader/boot_port.h"

namespace magstride::boot {

struct ImageExpect {
  ImageTarget target = ImageTarget::kApplication;
  uint32_t hardware_id = 0;
  const uint8_t* public_key = nullptr;  // image::kPublicKeyBytes
  uint32_t image_bytes = 0;             // header + payload; 0: any that fits the region
};

// Checks the image at region.offset; *header (optional) is filled when kOk.
BootStatus check_image(BootFlash& flash, const Region& region, const ImageExpect& expect,
                       image::Header* header = nullptr);

// The SHA-256 of n bytes of flash from offset; false if a read failed.
bool flash_sha256(BootFlash& flash, uint32_t offset, uint32_t n, uint8_t digest[image::kDigestBytes]);

}  // namespace magstride::boot
