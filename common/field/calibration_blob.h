// The magnet calibration blob: what the bench (calib/) exports and the MCU
// loads, without heap, into a fixed-capacity FieldCalibration.
//
// Byte layout, format version 1. Every multi-byte field is little-endian
// (decoded byte by byte, so the host's and the target's endianness never
// matter); floats are IEEE-754 binary32.
//
//   offset size  field
//   0      4     magic "MSCB"
//   4      2     u16 format_version (= 1)
//   6      2     u16 header_bytes (= 32)
//   8      4     u32 payload_bytes (everything between the header and the CRC)
//   12     4     u32 calibration_id (the bench's serial for this magnet)
//   16     2     u16 dipole_count (0..kMaxDipoles)
//   18     2     u16 grid_n_r      } residual grid; all three 0 for none,
//   20     2     u16 grid_n_theta  } otherwise n_r >= 2, n_theta >= 2,
//   22     2     u16 grid_n_phi    } n_phi >= 3, product <= kMaxGridNodes
//   24     4     f32 grid_r_min_m   (> 0)
//   28     4     f32 grid_r_max_m   (> r_min)
//   32     24*D  dipoles: moment x,y,z [A m^2], centre x,y,z [m] (magnet frame)
//   ...    12*N  grid values, N = n_r*n_theta*n_phi, index ((ir*n_theta)+it)*n_phi+ip,
//                each x,y,z of s = |r|^3 (B - B_dipoles) [uT m^3]
//   end    4     u32 CRC-32 (IEEE 802.3: reflected, poly 0xEDB88320, init and
//                final xor 0xFFFFFFFF) of every byte before it
//
// Why a resampled grid of the residual and not the bench's tetrahedral mesh:
// 64 KiB holds ~5000 grid nodes but only ~500 mesh vertices once the tetrahedra
// and their neighbours are stored, and a grid cell is found in constant time
// where a mesh needs a walk. The dipoles carry the 1/r^3 shape, so what is
// tabulated is the small, smooth part the dipoles miss; scaling it by |r|^3
// keeps the radial interpolation from being dominated by the steep falloff.
// The grid is spherical in (ln r, theta, phi) because the field's structure is
// radial and angular. See docs/calibration.md.
#pragma once

#include <cstddef>
#include <cstdint>

namespace magstride {

struct CalibrationDipole {
  float moment_Am2[3] = {0.f, 0.f, 0.f};
  float centre_m[3] = {0.f, 0.f, 0.f};
};

struct FieldCalibration {
  static constexpr uint16_t kFormatVersion = 1;
  static constexpr uint16_t kHeaderBytes = 32;
  static constexpr int kMaxDipoles = 8;
  static constexpr int kMaxGridNodes = 5200;
  // Header + all dipoles + the full grid + CRC: 62,660 bytes, under 64 KiB.
  static constexpr size_t kMaxBlobBytes =
      kHeaderBytes + 24u * kMaxDipoles + 12u * kMaxGridNodes + 4u;

  uint32_t calibration_id = 0;
  int dipole_count = 0;
  CalibrationDipole dipoles[kMaxDipoles];
  int n_r = 0, n_theta = 0, n_phi = 0;  // all zero: no grid
  float r_min_m = 0.f, r_max_m = 0.f;
  float grid_uT_m3[kMaxGridNodes][3] = {};

  bool has_grid() const { return n_r > 0; }
  int grid_nodes() const { return n_r * n_theta * n_phi; }
  int node_index(int ir, int it, int ip) const { return (ir * n_theta + it) * n_phi + ip; }
};

enum class BlobStatus : uint8_t {
  kOk = 0,
  kTooShort,        // fewer bytes than the header or than it announces
  kBadMagic,
  kBadVersion,
  kBadHeaderSize,
  kBadSize,         // payload_bytes disagrees with the counts, or trailing bytes
  kBadCrc,
  kTooManyDipoles,
  kBadGrid,         // dimensions or radii out of range
  kNonFinite,       // a NaN or infinity in the values
  kBufferTooSmall,  // encode only
  kInvalidInput,    // encode only: the FieldCalibration itself breaks the rules
};

const char* blob_status_text(BlobStatus s);

// CRC-32 (IEEE 802.3), bitwise: 2 KiB of table buys nothing at one check per boot.
uint32_t crc32_ieee(const uint8_t* data, size_t size, uint32_t crc = 0u);

// Total size of the blob encode() writes for `cal`.
size_t encoded_size(const FieldCalibration& cal);

// Writes the blob into buf; returns kOk and sets *written, or an error
// (nothing is promised about buf then).
BlobStatus encode_calibration(const FieldCalibration& cal, uint8_t* buf, size_t capacity,
                              size_t* written);

// Validates and decodes. On error, `out` is left untouched and *error_offset
// (if given) is the byte offset of the offending field.
BlobStatus decode_calibration(const uint8_t* data, size_t size, FieldCalibration& out,
                              size_t* error_offset = nullptr);

}  // namespace magstride
