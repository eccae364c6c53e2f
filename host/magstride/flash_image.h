// The host's side of a firmware image (common/protocol/firmware_image.h):
// keys as hex files, signing (`magstride sign`) and the checks `magstride
// flash` runs before it talks to a boot. Crypto is libsodium's:
// crypto_hash_sha256 over the payload, crypto_sign_ed25519 (detached) over
// header bytes [0, 128), the same calls the bootloader makes.
//
// KEY FILES (firmware/bootloader/keys/README.md): one line of lowercase hex,
// PREFIX.public 32 bytes (64 digits), PREFIX.secret 64 bytes (128 digits:
// libsodium's secret key, seed || public key), newline-terminated.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/protocol/firmware_image.h"

namespace magstride::flash {

// Exit statuses of keygen, sign and flash (flash's --help prints the table).
enum Exit : int {
  kExitOk = 0,
  kExitUsage = 2,         // bad usage, or an input file that cannot be read
  kExitIo = 3,            // output not written; the CAN interface or the GPIO lines cannot be used
  kExitNoAnswer = 10,     // no hello from the node (the application may be running)
  kExitWrongHardware = 11,
  kExitBadSignature = 12,
  kExitDigestMismatch = 13,
  kExitTransferTimeout = 14,
  kExitDowngrade = 15,
  kExitBadImage = 16,     // not an image: header, sizes, target, payload CRC
  kExitBootRefused = 17,  // the boot refused otherwise (flash error, too large, ...)
  kExitNoIdentity = 18,   // flashed, but the application did not report
};

struct Image {
  std::string path;
  std::vector<uint8_t> bytes;  // the whole file
  image::Header header;
  const uint8_t* payload() const { return bytes.data() + image::kHeaderBytes; }
};

// Reads a hex key file of exactly n bytes into out.
bool read_key(const std::string& path, size_t n, std::vector<uint8_t>* out, std::string* error);
// The hex line for bytes.
std::string to_hex(const uint8_t* bytes, size_t n);
// "1.2.3" -> {1, 2, 3} (each 0..255).
bool parse_version(const std::string& s, uint8_t out[3]);
std::string version_text(const uint8_t v[3]);
// 0x-prefixed hex or decimal, 32 bits.
bool parse_u32(const std::string& s, uint32_t* out);

// Reads path and checks the layout (header, payload size); *exit_status is
// kExitUsage (unreadable) or kExitBadImage when false.
bool load_image(const std::string& path, Image* out, int* exit_status, std::string* error);
// The Ed25519 signature over the header against public_key (32 bytes), the
// payload's SHA-256, then its CRC-32, in that order (a changed header is a
// bad signature, a changed payload a digest mismatch). Returns kExitOk,
// kExitBadSignature, kExitDigestMismatch or kExitBadImage (CRC), with the
// reason in *error.
int check_image(const Image& img, const uint8_t* public_key, std::string* error);

// A signed image of payload: header filled, digest and CRC computed, signed
// with secret_key (64 bytes).
std::vector<uint8_t> sign_image(const std::vector<uint8_t>& payload, uint32_t hardware_id, uint8_t target,
                                const uint8_t version[3], const uint8_t* secret_key);

// Writes bytes to path atomically (path.partial, fsync, rename); mode bits as
// given (an executable payload keeps no x bit: images are data).
bool write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes, unsigned mode, std::string* error);
// Creates path (refusing an existing one) with mode and writes text.
bool write_new_file(const std::string& path, const std::string& text, unsigned mode, std::string* error);
bool read_file(const std::string& path, std::vector<uint8_t>* out, std::string* error);

// The development key compiled in (firmware/bootloader/keys/dev-ed25519.public).
const char* default_public_key_path();

}  // namespace magstride::flash
