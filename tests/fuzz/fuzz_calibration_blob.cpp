// libFuzzer target: the calibration blob decoder (common/field/calibration_blob)
// and the field it builds. Each input is decoded twice: as it is, and with its
// last four bytes replaced by the CRC of the rest (else nearly every mutation
// stops at the CRC and the fields behind it go unfuzzed). Either way:
//   - a refusal leaves the output untouched (the decoder's contract: the MCU
//     keeps its previous calibration) and its error offset inside the blob;
//   - a blob that decodes encodes back to the same bytes (the radii aside
//     when there is no grid: they are not kept then);
//   - the decoded calibration builds TabulatedField<float> and <double>, which
//     are evaluated at the grid's corner nodes, across its radii and at fixed
//     points: a value there that breaks the interpolation (a sanitizer report)
//     is a finding, and `tabulated` says truly whether the grid contributed.
// Built and run by scripts/run-fuzz.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "common/field/calibration_blob.h"
#include "common/field/tabulated_field.h"

using magstride::BlobStatus;
using magstride::FieldCalibration;
using magstride::TabulatedField;
using magstride::Vec3;

namespace {

// Static: 62 kB each, and the MCU's is a static too.
FieldCalibration g_sentinel;
FieldCalibration g_out;
bool g_sentinel_set = false;

template <typename T>
void check_at(const TabulatedField<T>& field, const FieldCalibration& cal, const Vec3<T>& r_m) {
  const magstride::FieldSample<T> s = field.evaluate(r_m);
  if (!s.valid) {
    if (s.tabulated) __builtin_trap();
    return;
  }
  const T r = r_m.norm();
  const bool inside = cal.has_grid() && r >= T(cal.r_min_m) && r <= T(cal.r_max_m);
  if (s.tabulated != inside) __builtin_trap();
}

template <typename T>
void evaluate_field(const FieldCalibration& cal) {
  const TabulatedField<T> field(&cal);
  static const T dirs[][3] = {{0, 0, 1}, {0, 0, -1}, {1, 0, 0}, {0.6f, 0.8f, 0}, {-0.48f, 0.6f, 0.64f},
                              {0.36f, -0.48f, -0.8f}, {-1, 0, 0}, {0, -1, 0}};
  const T radii[] = {T(0.01), T(0.03), T(0.05), T(0.1), T(0.3), T(1), T(3)};
  for (const auto& d : dirs)
    for (const T r : radii) check_at(field, cal, Vec3<T>(d[0] * r, d[1] * r, d[2] * r));
  check_at(field, cal, Vec3<T>(T(0.03), T(0), T(0)));
  check_at(field, cal, Vec3<T>(std::numeric_limits<T>::quiet_NaN(), T(0), T(0.1)));
  if (!cal.has_grid()) return;
  const T r_min = T(cal.r_min_m), r_max = T(cal.r_max_m);
  for (const T r : {r_min, r_max, std::sqrt(r_min * r_max), (r_min + r_max) / T(2)})
    for (const auto& d : dirs) check_at(field, cal, Vec3<T>(d[0] * r, d[1] * r, d[2] * r));
  const int corners[][3] = {{0, 0, 0},
                            {cal.n_r - 1, 0, 0},
                            {0, cal.n_theta - 1, cal.n_phi - 1},
                            {cal.n_r - 1, cal.n_theta - 1, cal.n_phi - 1},
                            {cal.n_r / 2, cal.n_theta / 2, cal.n_phi / 2}};
  for (const auto& c : corners) check_at(field, cal, TabulatedField<T>::node_position(cal, c[0], c[1], c[2]));
}

void decode_and_check(const uint8_t* data, size_t size) {
  std::memcpy(&g_out, &g_sentinel, sizeof g_out);
  size_t at = 0;
  const BlobStatus st = magstride::decode_calibration(data, size, g_out, &at);
  if (st != BlobStatus::kOk) {
    if (std::memcmp(&g_out, &g_sentinel, sizeof g_out) != 0) __builtin_trap();
    if (at > size) __builtin_trap();
    if (st == BlobStatus::kBufferTooSmall || st == BlobStatus::kInvalidInput) __builtin_trap();  // encode's only
    return;
  }
  if (at != 0) __builtin_trap();
  const FieldCalibration& cal = g_out;
  if (magstride::encoded_size(cal) != size) __builtin_trap();
  std::vector<uint8_t> again(size);
  size_t written = 0;
  if (magstride::encode_calibration(cal, again.data(), again.size(), &written) != BlobStatus::kOk || written != size)
    __builtin_trap();
  std::vector<uint8_t> expected(data, data + size);
  if (!cal.has_grid()) {
    // Not kept without a grid: the encoder writes zeros, and the CRC follows.
    std::memset(expected.data() + 24, 0, 8);
    const uint32_t crc = magstride::crc32_ieee(expected.data(), size - 4);
    for (int i = 0; i < 4; ++i) expected[size - 4 + i] = static_cast<uint8_t>(crc >> (8 * i));
  }
  if (again != expected) __builtin_trap();
  evaluate_field<float>(cal);
  evaluate_field<double>(cal);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (!g_sentinel_set) {
    // A pattern no decode writes: a refusal that touched the output shows.
    std::memset(&g_sentinel, 0xA5, sizeof g_sentinel);
    g_sentinel_set = true;
  }
  decode_and_check(data, size);
  if (size < 4) return 0;
  std::vector<uint8_t> fixed(data, data + size);
  const uint32_t crc = magstride::crc32_ieee(fixed.data(), size - 4);
  for (int i = 0; i < 4; ++i) fixed[size - 4 + i] = static_cast<uint8_t>(crc >> (8 * i));
  decode_and_check(fixed.data(), fixed.size());
  return 0;
}
