// magstride keygen and magstride sign: the key pair and the signed image a
// boot accepts (common/protocol/firmware_image.h). Keys as in
// firmware/bootloader/keys/README.md; the secret never leaves its file but
// for the signature.
#include <sodium.h>
#include <sys/stat.h>

#include <cstdio>
#include <memory>
#include <string>

#include "common/field/calibration_blob.h"
#include "common/protocol/boot_protocol.h"
#include "host/magstride/commands.h"
#include "host/magstride/flash_image.h"

namespace magstride::cli {

namespace {

using namespace magstride::flash;

struct KeygenOptions {
  std::string out;
};

struct SignOptions {
  std::string payload, key, hardware_id, version, target, out;
};

bool exists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0;
}

int run_keygen(const KeygenOptions& o) {
  const char* prog = "magstride keygen";
  const std::string pub = o.out + ".public", sec = o.out + ".secret";
  for (const std::string& p : {pub, sec}) {
    if (exists(p)) {
      std::fprintf(stderr, "%s: %s exists: refusing to overwrite a key (remove it first)\n", prog, p.c_str());
      return kExitIo;
    }
  }
  if (sodium_init() < 0) {
    std::fprintf(stderr, "%s: libsodium could not initialise\n", prog);
    return kExitIo;
  }
  uint8_t pk[crypto_sign_ed25519_PUBLICKEYBYTES], sk[crypto_sign_ed25519_SECRETKEYBYTES];
  crypto_sign_ed25519_keypair(pk, sk);
  std::string err;
  std::string sec_text = to_hex(sk, sizeof sk) + "\n";
  sodium_memzero(sk, sizeof sk);
  const bool ok = write_new_file(sec, sec_text, 0600, &err);
  sodium_memzero(&sec_text[0], sec_text.size());
  if (!ok) {
    std::fprintf(stderr, "%s: %s\n", prog, err.c_str());
    return kExitIo;
  }
  if (!write_new_file(pub, to_hex(pk, sizeof pk) + "\n", 0644, &err)) {
    std::fprintf(stderr, "%s: %s\n", prog, err.c_str());
    return kExitIo;
  }
  std::fprintf(stderr, "%s: wrote %s (mode 0600: keep it off the repository) and %s\n", prog, sec.c_str(),
               pub.c_str());
  std::printf("%s\n", to_hex(pk, sizeof pk).c_str());
  return kExitOk;
}

// The secret key file, checked: its second half is the public key its seed makes.
bool load_secret(const std::string& path, std::vector<uint8_t>* sk, std::string* err) {
  if (!read_key(path, crypto_sign_ed25519_SECRETKEYBYTES, sk, err)) return false;
  uint8_t pk[crypto_sign_ed25519_PUBLICKEYBYTES], sk2[crypto_sign_ed25519_SECRETKEYBYTES];
  crypto_sign_ed25519_seed_keypair(pk, sk2, sk->data());
  const bool match = sodium_memcmp(sk2, sk->data(), sizeof sk2) == 0;
  sodium_memzero(sk2, sizeof sk2);
  if (!match) *err = path + ": not an Ed25519 secret key (its public half does not match its seed)";
  return match;
}

int run_sign(const SignOptions& o) {
  const char* prog = "magstride sign";
  if (sodium_init() < 0) return kExitIo;
  uint32_t hardware_id = 0;
  uint8_t version[3];
  if (!parse_u32(o.hardware_id, &hardware_id)) {
    std::fprintf(stderr, "%s: --hardware-id %s: not a 32-bit number (0x1234ABCD or decimal)\n", prog,
                 o.hardware_id.c_str());
    return kExitUsage;
  }
  if (!parse_version(o.version, version)) {
    std::fprintf(stderr, "%s: --version %s: not MAJOR.MINOR.PATCH (each 0..255)\n", prog, o.version.c_str());
    return kExitUsage;
  }
  const uint8_t target = static_cast<uint8_t>(o.target == "application" ? boot::ImageTarget::kApplication
                                                                        : boot::ImageTarget::kCalibration);
  std::string err;
  std::vector<uint8_t> payload, sk;
  if (!read_file(o.payload, &payload, &err) || !load_secret(o.key, &sk, &err)) {
    std::fprintf(stderr, "%s: %s\n", prog, err.c_str());
    return kExitUsage;
  }
  if (payload.empty() || payload.size() > boot::kMaxImageBytes - image::kHeaderBytes) {
    std::fprintf(stderr, "%s: %s: %zu bytes: a payload is 1 to %u bytes\n", prog, o.payload.c_str(), payload.size(),
                 boot::kMaxImageBytes - image::kHeaderBytes);
    return kExitUsage;
  }
  if (target == static_cast<uint8_t>(boot::ImageTarget::kCalibration)) {
    auto cal = std::make_unique<FieldCalibration>();
    size_t at = 0;
    const BlobStatus s = decode_calibration(payload.data(), payload.size(), *cal, &at);
    if (s != BlobStatus::kOk) {
      std::fprintf(stderr, "%s: %s: not a calibration blob (%s at byte %zu; `magstride-calib export` writes one)\n",
                   prog, o.payload.c_str(), blob_status_text(s), at);
      return kExitUsage;
    }
  }
  const std::vector<uint8_t> img = sign_image(payload, hardware_id, target, version, sk.data());
  // Checked as flash will check it, with the key's own public half.
  Image check;
  int status = 0;
  check.bytes = img;
  check.path = o.out;
  image::read_header(img.data(), &check.header);
  status = check_image(check, sk.data() + crypto_sign_ed25519_SEEDBYTES, &err);
  sodium_memzero(sk.data(), sk.size());
  if (status != kExitOk) {
    std::fprintf(stderr, "%s: internal error: the new image does not check: %s\n", prog, err.c_str());
    return kExitIo;
  }
  if (!write_file_atomic(o.out, img, 0644, &err)) {
    std::fprintf(stderr, "%s: %s\n", prog, err.c_str());
    return kExitIo;
  }
  std::fprintf(stderr, "%s: %s: %s %s for hardware 0x%08X, payload %zu bytes, CRC-32 0x%08X, SHA-256 %s\n", prog,
               o.out.c_str(), o.target.c_str(), version_text(version).c_str(), hardware_id, payload.size(),
               check.header.payload_crc32, to_hex(check.header.payload_sha256, image::kDigestBytes).c_str());
  return kExitOk;
}

}  // namespace

void add_keygen(CLI::App& app, int* status) {
  auto o = std::make_shared<KeygenOptions>();
  CLI::App* sub = app.add_subcommand("keygen", "make an Ed25519 key pair for signing images (libsodium)");
  sub->footer(
      "Writes PREFIX.secret (mode 0600; libsodium's 64-byte secret key as hex) and PREFIX.public\n"
      "(32 bytes as hex), and prints the public key. Never overwrites: an existing file is an error.\n"
      "A boot accepts images signed by the key its bootloader holds (firmware/bootloader/keys/README.md).\n"
      "Exit status: 0 written, 2 bad usage, 3 a file exists or cannot be written.");
  sub->add_option("--out", o->out, "path prefix of the two files")->required()->type_name("PREFIX");
  sub->callback([o, status] { *status = run_keygen(*o); });
}

void add_sign(CLI::App& app, int* status) {
  auto o = std::make_shared<SignOptions>();
  CLI::App* sub = app.add_subcommand("sign", "make a signed image of a payload for `magstride flash`");
  sub->footer(
      "The image: a 512-byte header (common/protocol/firmware_image.h: hardware id, target, version,\n"
      "payload size, CRC-32, SHA-256) signed with Ed25519 over its first 128 bytes, then PAYLOAD.\n"
      "PAYLOAD is the application's binary (e.g. build/release/firmware/magstride-fw-posix for the posix\n"
      "bootloader) or a calibration blob (`magstride-calib export`, checked here).\n"
      "The image is written atomically (IMAGE.partial, renamed when complete).\n"
      "Exit status: 0 written, 2 bad usage or an unreadable/invalid input, 3 output error.");
  sub->add_option("payload", o->payload, "the payload file")->required()->type_name("PAYLOAD");
  sub->add_option("--key", o->key, "the secret key file (magstride keygen; the development key: "
                                   "firmware/bootloader/keys/dev-ed25519.secret)")
      ->required()
      ->type_name("SECRET");
  sub->add_option("--hardware-id", o->hardware_id, "the board the image is for (0x... or decimal)")
      ->required()
      ->type_name("X");
  sub->add_option("--version", o->version, "the image's version")->required()->type_name("A.B.C");
  sub->add_option("--target", o->target, "what the image replaces on the boot")
      ->required()
      ->check(CLI::IsMember({"application", "calibration"}))
      ->type_name("application|calibration");
  sub->add_option("--out", o->out, "the image file to write")->required()->type_name("IMAGE");
  sub->callback([o, status] { *status = run_sign(*o); });
}

}  // namespace magstride::cli
