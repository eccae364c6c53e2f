#include "common/field/calibration_blob.h"

#include <cmath>
#include <cstring>

#include "common/protocol/little_endian.h"

namespace magstride {

namespace {

constexpr uint8_t kMagic[4] = {'M', 'S', 'C', 'B'};

using le::get_f32;
using le::get_u16;
using le::get_u32;
using le::put_f32;
using le::put_u16;
using le::put_u32;

bool grid_dims_ok(int n_r, int n_theta, int n_phi) {
  if (n_r == 0 && n_theta == 0 && n_phi == 0) return true;
  if (n_r < 2 || n_theta < 2 || n_phi < 3) return false;
  // Each within the limit first, then the product in 64 bits: three u16
  // dimensions overflow an int (253 x 4096 x 65280, a fuzzer's find).
  constexpr int64_t kMax = FieldCalibration::kMaxGridNodes;
  if (n_r > kMax || n_theta > kMax || n_phi > kMax) return false;
  return int64_t{n_r} * n_theta * n_phi <= kMax;
}

bool radii_ok(float r_min, float r_max) {
  return std::isfinite(r_min) && std::isfinite(r_max) && r_min > 0.f && r_max > r_min;
}

size_t payload_size(int dipoles, int nodes) {
  return 24u * static_cast<size_t>(dipoles) + 12u * static_cast<size_t>(nodes);
}

}  // namespace

const char* blob_status_text(BlobStatus s) {
  switch (s) {
    case BlobStatus::kOk: return "ok";
    case BlobStatus::kTooShort: return "blob shorter than its header or than the header announces";
    case BlobStatus::kBadMagic: return "not a magstride calibration blob (bad magic)";
    case BlobStatus::kBadVersion: return "unsupported format version";
    case BlobStatus::kBadHeaderSize: return "unexpected header size";
    case BlobStatus::kBadSize: return "payload size disagrees with the counts in the header";
    case BlobStatus::kBadCrc: return "CRC mismatch (corrupt blob)";
    case BlobStatus::kTooManyDipoles: return "more dipoles than the firmware holds";
    case BlobStatus::kBadGrid: return "grid dimensions or radii out of range";
    case BlobStatus::kNonFinite: return "NaN or infinity in the values";
    case BlobStatus::kBufferTooSmall: return "output buffer too small";
    case BlobStatus::kInvalidInput: return "calibration breaks the format's limits";
  }
  return "unknown status";
}

uint32_t crc32_ieee(const uint8_t* data, size_t size, uint32_t crc) {
  crc = ~crc;
  for (size_t i = 0; i < size; ++i) {
    crc ^= data[i];
    for (int b = 0; b < 8; ++b) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

size_t encoded_size(const FieldCalibration& cal) {
  const int nodes = cal.has_grid() ? cal.grid_nodes() : 0;
  return FieldCalibration::kHeaderBytes + payload_size(cal.dipole_count, nodes) + 4u;
}

BlobStatus encode_calibration(const FieldCalibration& cal, uint8_t* buf, size_t capacity,
                              size_t* written) {
  if (cal.dipole_count < 0 || cal.dipole_count > FieldCalibration::kMaxDipoles) {
    return BlobStatus::kInvalidInput;
  }
  if (!grid_dims_ok(cal.n_r, cal.n_theta, cal.n_phi)) return BlobStatus::kInvalidInput;
  if (cal.has_grid() && !radii_ok(cal.r_min_m, cal.r_max_m)) return BlobStatus::kInvalidInput;
  const size_t total = encoded_size(cal);
  if (capacity < total) return BlobStatus::kBufferTooSmall;
  const int nodes = cal.has_grid() ? cal.grid_nodes() : 0;

  uint8_t* p = buf;
  std::memcpy(p, kMagic, 4);
  put_u16(p + 4, FieldCalibration::kFormatVersion);
  put_u16(p + 6, FieldCalibration::kHeaderBytes);
  put_u32(p + 8, static_cast<uint32_t>(payload_size(cal.dipole_count, nodes)));
  put_u32(p + 12, cal.calibration_id);
  put_u16(p + 16, static_cast<uint16_t>(cal.dipole_count));
  put_u16(p + 18, static_cast<uint16_t>(cal.n_r));
  put_u16(p + 20, static_cast<uint16_t>(cal.n_theta));
  put_u16(p + 22, static_cast<uint16_t>(cal.n_phi));
  put_f32(p + 24, cal.has_grid() ? cal.r_min_m : 0.f);
  put_f32(p + 28, cal.has_grid() ? cal.r_max_m : 0.f);
  p += FieldCalibration::kHeaderBytes;
  for (int d = 0; d < cal.dipole_count; ++d) {
    for (int i = 0; i < 3; ++i) {
      if (!std::isfinite(cal.dipoles[d].moment_Am2[i]) || !std::isfinite(cal.dipoles[d].centre_m[i])) {
        return BlobStatus::kNonFinite;
      }
      put_f32(p + 4 * i, cal.dipoles[d].moment_Am2[i]);
      put_f32(p + 12 + 4 * i, cal.dipoles[d].centre_m[i]);
    }
    p += 24;
  }
  for (int n = 0; n < nodes; ++n) {
    for (int i = 0; i < 3; ++i) {
      if (!std::isfinite(cal.grid_uT_m3[n][i])) return BlobStatus::kNonFinite;
      put_f32(p + 4 * i, cal.grid_uT_m3[n][i]);
    }
    p += 12;
  }
  put_u32(p, crc32_ieee(buf, total - 4u));
  *written = total;
  return BlobStatus::kOk;
}

BlobStatus decode_calibration(const uint8_t* data, size_t size, FieldCalibration& out,
                              size_t* error_offset) {
  size_t dummy = 0;
  size_t& at = error_offset ? *error_offset : dummy;
  at = 0;
  if (data == nullptr || size < FieldCalibration::kHeaderBytes + 4u) return BlobStatus::kTooShort;
  if (std::memcmp(data, kMagic, 4) != 0) return BlobStatus::kBadMagic;
  at = 4;
  if (get_u16(data + 4) != FieldCalibration::kFormatVersion) return BlobStatus::kBadVersion;
  at = 6;
  if (get_u16(data + 6) != FieldCalibration::kHeaderBytes) return BlobStatus::kBadHeaderSize;
  at = 8;
  const uint32_t payload = get_u32(data + 8);
  if (payload > FieldCalibration::kMaxBlobBytes) return BlobStatus::kBadSize;
  const size_t total = FieldCalibration::kHeaderBytes + size_t(payload) + 4u;
  if (size < total) return BlobStatus::kTooShort;
  if (size > total) {
    at = total;
    return BlobStatus::kBadSize;
  }
  // The CRC first: a corrupt blob is reported as corrupt, not as whatever
  // field the corruption happened to land in.
  at = total - 4u;
  if (crc32_ieee(data, total - 4u) != get_u32(data + total - 4u)) return BlobStatus::kBadCrc;
  at = 16;
  const int dipoles = get_u16(data + 16);
  if (dipoles > FieldCalibration::kMaxDipoles) return BlobStatus::kTooManyDipoles;
  at = 18;
  const int n_r = get_u16(data + 18), n_theta = get_u16(data + 20), n_phi = get_u16(data + 22);
  if (!grid_dims_ok(n_r, n_theta, n_phi)) return BlobStatus::kBadGrid;
  const int nodes = n_r * n_theta * n_phi;
  at = 24;
  const float r_min = get_f32(data + 24), r_max = get_f32(data + 28);
  if (nodes > 0 && !radii_ok(r_min, r_max)) return BlobStatus::kBadGrid;
  at = 8;
  if (payload != payload_size(dipoles, nodes)) return BlobStatus::kBadSize;
  const uint8_t* values = data + FieldCalibration::kHeaderBytes;
  const size_t n_floats = 6u * size_t(dipoles) + 3u * size_t(nodes);
  for (size_t i = 0; i < n_floats; ++i) {
    if (!std::isfinite(get_f32(values + 4 * i))) {
      at = FieldCalibration::kHeaderBytes + 4 * i;
      return BlobStatus::kNonFinite;
    }
  }

  out.calibration_id = get_u32(data + 12);
  out.dipole_count = dipoles;
  const uint8_t* p = values;
  for (int d = 0; d < dipoles; ++d) {
    for (int i = 0; i < 3; ++i) {
      out.dipoles[d].moment_Am2[i] = get_f32(p + 4 * i);
      out.dipoles[d].centre_m[i] = get_f32(p + 12 + 4 * i);
    }
    p += 24;
  }
  out.n_r = n_r;
  out.n_theta = n_theta;
  out.n_phi = n_phi;
  out.r_min_m = nodes > 0 ? r_min : 0.f;
  out.r_max_m = nodes > 0 ? r_max : 0.f;
  for (int n = 0; n < nodes; ++n) {
    for (int i = 0; i < 3; ++i) out.grid_uT_m3[n][i] = get_f32(p + 4 * i);
    p += 12;
  }
  at = 0;
  return BlobStatus::kOk;
}

}  // namespace magstride
