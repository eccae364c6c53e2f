#include "common/protocol/firmware_image.h"

#include "common/protocol/little_endian.h"

namespace magstride::image {

void write_header(const Header& h, uint8_t out[kHeaderBytes]) {
  for (uint32_t i = 0; i < kHeaderBytes; ++i) out[i] = 0;
  le::put_u32(out + 0, kMagic);
  le::put_u16(out + 4, kHeaderVersion);
  le::put_u16(out + 6, static_cast<uint16_t>(kHeaderBytes));
  le::put_u32(out + 8, h.hardware_id);
  out[12] = h.target;
  for (int i = 0; i < 3; ++i) out[16 + i] = h.version[i];
  le::put_u32(out + 20, h.payload_bytes);
  le::put_u32(out + 24, h.payload_crc32);
  for (size_t i = 0; i < kDigestBytes; ++i) out[32 + i] = h.payload_sha256[i];
  for (size_t i = 0; i < kSignatureBytes; ++i) out[kSignatureOffset + i] = h.signature[i];
}

HeaderCheck read_header(const uint8_t in[kHeaderBytes], Header* out) {
  if (le::get_u32(in + 0) != kMagic) return HeaderCheck::kBadMagic;
  if (le::get_u16(in + 4) != kHeaderVersion) return HeaderCheck::kBadVersion;
  if (le::get_u16(in + 6) != kHeaderBytes) return HeaderCheck::kBadSize;
  if (in[12] != 1 && in[12] != 2) return HeaderCheck::kBadTarget;
  Header h;
  h.hardware_id = le::get_u32(in + 8);
  h.target = in[12];
  for (int i = 0; i < 3; ++i) h.version[i] = in[16 + i];
  h.payload_bytes = le::get_u32(in + 20);
  h.payload_crc32 = le::get_u32(in + 24);
  for (size_t i = 0; i < kDigestBytes; ++i) h.payload_sha256[i] = in[32 + i];
  for (size_t i = 0; i < kSignatureBytes; ++i) h.signature[i] = in[kSignatureOffset + i];
  *out = h;
  return HeaderCheck::kOk;
}

bool version_less(const uint8_t a[3], const uint8_t b[3]) {
  for (int i = 0; i < 3; ++i) {
    if (a[i] != b[i]) return a[i] < b[i];
  }
  return false;
}

}  // namespace magstride::image
