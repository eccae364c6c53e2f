// The image file a boot accepts: a 512-byte header, then the payload (the
// application's binary, or a calibration blob). The host writes it
// (`magstride sign`), the bootloader checks it before every jump and before
// every install. No crypto here: the digest and the signature are computed
// and checked by libsodium on both sides (crypto_hash_sha256,
// crypto_sign_ed25519); this is only the byte layout.
//
// HEADER (little-endian, 512 bytes; the application's vector table follows
// at slot + 512, which Cortex-M7's VTOR alignment allows for <= 128 vectors)
//
//   offset size
//   0      4   magic 0x4D49534D ("MSIM" in memory order)
//   4      2   header_version (kHeaderVersion)
//   6      2   header_bytes (kHeaderBytes)
//   8      4   hardware_id: the board the image is for (the boot's own id
//              must be equal)
//   12     1   target (boot::ImageTarget: 1 application, 2 calibration)
//   13     3   0
//   16     1   version major   17  minor   18  patch   19  0
//   20     4   payload_bytes
//   24     4   payload_crc32 (CRC-32/IEEE: the calibration's identity, as the
//              Identity frame's calibration_crc reports it)
//   28     4   0
//   32     32  payload_sha256
//   64     64  0
//   128    64  signature: Ed25519 (detached) over header bytes 0..127
//   192    320 0
//
// The signature covers the digest, so it covers the payload. A reader checks
// magic, header_version, header_bytes and the target; the caller checks the
// sizes against its slot, the hardware id, the digest and the signature.
#pragma once

#include <cstddef>
#include <cstdint>

namespace magstride::image {

constexpr uint32_t kMagic = 0x4D49534Du;
constexpr uint16_t kHeaderVersion = 1;
constexpr uint32_t kHeaderBytes = 512;
constexpr uint32_t kSignedBytes = 128;  // the signature covers header bytes [0, 128)
constexpr uint32_t kSignatureOffset = 128;
constexpr size_t kDigestBytes = 32, kSignatureBytes = 64, kPublicKeyBytes = 32;

struct Header {
  uint32_t hardware_id = 0;
  uint8_t target = 0;  // boot::ImageTarget
  uint8_t version[3] = {0, 0, 0};
  uint32_t payload_bytes = 0;
  uint32_t payload_crc32 = 0;
  uint8_t payload_sha256[kDigestBytes] = {};
  uint8_t signature[kSignatureBytes] = {};
};

enum class HeaderCheck : uint8_t { kOk, kBadMagic, kBadVersion, kBadSize, kBadTarget };

// Writes the 512 header bytes (zero where the layout says 0).
void write_header(const Header& h, uint8_t out[kHeaderBytes]);
// Parses and checks the layout; *out is filled when kOk.
HeaderCheck read_header(const uint8_t in[kHeaderBytes], Header* out);

// version a < b, compared major, minor, patch.
bool version_less(const uint8_t a[3], const uint8_t b[3]);

}  // namespace magstride::image
