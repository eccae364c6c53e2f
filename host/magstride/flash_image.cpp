#include "host/magstride/flash_image.h"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "common/field/calibration_blob.h"

#ifndef MAGSTRIDE_DEV_PUBLIC_KEY
#define MAGSTRIDE_DEV_PUBLIC_KEY "firmware/bootloader/keys/dev-ed25519.public"
#endif

namespace magstride::flash {
namespace {

void sodium_once() {
  static const bool ok = sodium_init() >= 0;
  if (!ok) {
    std::fprintf(stderr, "magstride: libsodium could not initialise\n");
    std::abort();
  }
}

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string errno_text(const std::string& what, const std::string& path) {
  return what + " " + path + ": " + std::strerror(errno);
}

bool write_all(int fd, const uint8_t* p, size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

}  // namespace

const char* default_public_key_path() { return MAGSTRIDE_DEV_PUBLIC_KEY; }

std::string to_hex(const uint8_t* bytes, size_t n) {
  static const char kDigits[] = "0123456789abcdef";
  std::string s;
  s.reserve(2 * n);
  for (size_t i = 0; i < n; ++i) {
    s += kDigits[bytes[i] >> 4];
    s += kDigits[bytes[i] & 15];
  }
  return s;
}

bool read_file(const std::string& path, std::vector<uint8_t>* out, std::string* error) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) {
    *error = errno_text("cannot open", path);
    return false;
  }
  out->clear();
  uint8_t buf[65536];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out->insert(out->end(), buf, buf + n);
  const bool bad = std::ferror(f) != 0;
  std::fclose(f);
  if (bad) *error = errno_text("cannot read", path);
  return !bad;
}

bool read_key(const std::string& path, size_t n, std::vector<uint8_t>* out, std::string* error) {
  std::vector<uint8_t> text;
  if (!read_file(path, &text, error)) return false;
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r' || text.back() == ' ')) text.pop_back();
  if (text.size() != 2 * n) {
    *error = path + ": not a key of " + std::to_string(n) + " bytes (" + std::to_string(2 * n) +
             " hex digits on one line expected, found " + std::to_string(text.size()) + " characters)";
    return false;
  }
  out->assign(n, 0);
  for (size_t i = 0; i < n; ++i) {
    const int hi = hex_digit(static_cast<char>(text[2 * i])), lo = hex_digit(static_cast<char>(text[2 * i + 1]));
    if (hi < 0 || lo < 0) {
      *error = path + ": not hex at character " + std::to_string(2 * i + 1);
      return false;
    }
    (*out)[i] = static_cast<uint8_t>(hi << 4 | lo);
  }
  return true;
}

bool parse_version(const std::string& s, uint8_t out[3]) {
  unsigned a, b, c;
  char tail;
  if (std::sscanf(s.c_str(), "%u.%u.%u%c", &a, &b, &c, &tail) != 3 || a > 255 || b > 255 || c > 255) return false;
  out[0] = static_cast<uint8_t>(a);
  out[1] = static_cast<uint8_t>(b);
  out[2] = static_cast<uint8_t>(c);
  return true;
}

std::string version_text(const uint8_t v[3]) {
  return std::to_string(v[0]) + "." + std::to_string(v[1]) + "." + std::to_string(v[2]);
}

bool parse_u32(const std::string& s, uint32_t* out) {
  if (s.empty() || s[0] == '-') return false;
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(s.c_str(), &end, 0);
  if (errno != 0 || *end != '\0' || v > 0xFFFFFFFFull) return false;
  *out = static_cast<uint32_t>(v);
  return true;
}

bool load_image(const std::string& path, Image* out, int* exit_status, std::string* error) {
  out->path = path;
  if (!read_file(path, &out->bytes, error)) {
    *exit_status = kExitUsage;
    return false;
  }
  *exit_status = kExitBadImage;
  if (out->bytes.size() < image::kHeaderBytes) {
    *error = path + ": not a firmware image (" + std::to_string(out->bytes.size()) + " bytes, shorter than the " +
             std::to_string(image::kHeaderBytes) + "-byte header)";
    return false;
  }
  static const char* const kWhy[] = {"", "bad magic (not a magstride image)", "unknown header version",
                                     "bad header size", "bad target (neither application nor calibration)"};
  const image::HeaderCheck c = image::read_header(out->bytes.data(), &out->header);
  if (c != image::HeaderCheck::kOk) {
    *error = path + ": " + kWhy[static_cast<int>(c)];
    return false;
  }
  const uint64_t payload = out->bytes.size() - image::kHeaderBytes;
  if (payload != out->header.payload_bytes) {
    *error = path + ": the header says " + std::to_string(out->header.payload_bytes) + " payload bytes, the file has " +
             std::to_string(payload) + " (truncated or padded)";
    return false;
  }
  *exit_status = kExitOk;
  return true;
}

int check_image(const Image& img, const uint8_t* public_key, std::string* error) {
  sodium_once();
  const uint32_t n = img.header.payload_bytes;
  // The signature first: it covers the header, so a changed header (digest
  // included) is a bad signature, and a changed payload a digest mismatch.
  if (crypto_sign_ed25519_verify_detached(img.bytes.data() + image::kSignatureOffset, img.bytes.data(),
                                          image::kSignedBytes, public_key) != 0) {
    *error = img.path + ": the signature does not verify with this public key";
    return kExitBadSignature;
  }
  uint8_t digest[crypto_hash_sha256_BYTES];
  crypto_hash_sha256(digest, img.payload(), n);
  if (std::memcmp(digest, img.header.payload_sha256, sizeof digest) != 0) {
    *error = img.path + ": the payload's SHA-256 does not match the header's digest (damaged or altered payload)";
    return kExitDigestMismatch;
  }
  // Signature and digest hold, so this is what the signer wrote: a header
  // made by something other than `magstride sign`.
  if (crc32_ieee(img.payload(), n) != img.header.payload_crc32) {
    *error = img.path + ": the payload's CRC-32 does not match the (signed) header's";
    return kExitBadImage;
  }
  return kExitOk;
}

std::vector<uint8_t> sign_image(const std::vector<uint8_t>& payload, uint32_t hardware_id, uint8_t target,
                                const uint8_t version[3], const uint8_t* secret_key) {
  sodium_once();
  image::Header h;
  h.hardware_id = hardware_id;
  h.target = target;
  for (int i = 0; i < 3; ++i) h.version[i] = version[i];
  h.payload_bytes = static_cast<uint32_t>(payload.size());
  h.payload_crc32 = crc32_ieee(payload.data(), payload.size());
  crypto_hash_sha256(h.payload_sha256, payload.data(), payload.size());
  std::vector<uint8_t> out(image::kHeaderBytes + payload.size());
  image::write_header(h, out.data());  // signature zero: not part of the signed bytes
  crypto_sign_ed25519_detached(h.signature, nullptr, out.data(), image::kSignedBytes, secret_key);
  image::write_header(h, out.data());
  std::copy(payload.begin(), payload.end(), out.begin() + image::kHeaderBytes);
  return out;
}

bool write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes, unsigned mode, std::string* error) {
  const std::string partial = path + ".partial";
  const int fd = ::open(partial.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, mode);
  if (fd < 0) {
    *error = errno_text("cannot create", partial);
    return false;
  }
  const bool ok = write_all(fd, bytes.data(), bytes.size()) && ::fchmod(fd, mode) == 0 && ::fsync(fd) == 0;
  const int saved = errno;
  ::close(fd);
  if (!ok || ::rename(partial.c_str(), path.c_str()) != 0) {
    if (ok) *error = errno_text("cannot rename to", path);
    else {
      errno = saved;
      *error = errno_text("cannot write", partial);
    }
    ::unlink(partial.c_str());
    return false;
  }
  return true;
}

bool write_new_file(const std::string& path, const std::string& text, unsigned mode, std::string* error) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, mode);
  if (fd < 0) {
    *error = errno == EEXIST ? path + " exists: refusing to overwrite a key" : errno_text("cannot create", path);
    return false;
  }
  const bool ok = write_all(fd, reinterpret_cast<const uint8_t*>(text.data()), text.size()) &&
                  ::fchmod(fd, mode) == 0 && ::fsync(fd) == 0;
  if (!ok) *error = errno_text("cannot write", path);
  ::close(fd);
  if (!ok) ::unlink(path.c_str());
  return ok;
}

}  // namespace magstride::flash
