// The calibration blob (common/field/calibration_blob.h) and the tabulated
// field the firmware evaluates from it.
#include <cmath>
#include <cstring>
#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "common/field/calibration_blob.h"
#include "common/field/tabulated_field.h"

namespace magstride {
namespace {

std::unique_ptr<FieldCalibration> random_calibration(std::mt19937_64& rng, int dipoles, int n_r, int n_t, int n_p) {
  auto c = std::make_unique<FieldCalibration>();
  std::normal_distribution<float> nd(0.f, 1.f);
  c->calibration_id = static_cast<uint32_t>(rng());
  c->dipole_count = dipoles;
  for (int d = 0; d < dipoles; ++d) {
    for (int i = 0; i < 3; ++i) {
      c->dipoles[d].moment_Am2[i] = (i == 2 ? 3.3f : 0.f) / float(dipoles) + 0.01f * nd(rng);
      c->dipoles[d].centre_m[i] = 0.002f * nd(rng);
    }
  }
  c->n_r = n_r;
  c->n_theta = n_t;
  c->n_phi = n_p;
  if (n_r > 0) {
    c->r_min_m = 0.05f;
    c->r_max_m = 0.6f;
    for (int n = 0; n < c->grid_nodes(); ++n)
      for (int i = 0; i < 3; ++i) c->grid_uT_m3[n][i] = 1e-3f * nd(rng);
  }
  return c;
}

std::vector<uint8_t> encode(const FieldCalibration& c) {
  std::vector<uint8_t> buf(FieldCalibration::kMaxBlobBytes);
  size_t n = 0;
  EXPECT_EQ(encode_calibration(c, buf.data(), buf.size(), &n), BlobStatus::kOk);
  buf.resize(n);
  return buf;
}

TEST(Crc32, MatchesTheStandardCheckValue) {
  const char* s = "123456789";
  EXPECT_EQ(crc32_ieee(reinterpret_cast<const uint8_t*>(s), 9), 0xCBF43926u);
  // Incremental use gives the same result.
  const uint32_t part = crc32_ieee(reinterpret_cast<const uint8_t*>(s), 4);
  EXPECT_EQ(crc32_ieee(reinterpret_cast<const uint8_t*>(s) + 4, 5, part), 0xCBF43926u);
}

TEST(CalibrationBlob, RoundTripsExactly) {
  std::mt19937_64 rng(11);
  for (int dipoles : {0, 1, 3, 8}) {
    for (auto dims : {std::array<int, 3>{0, 0, 0}, std::array<int, 3>{2, 2, 3}, std::array<int, 3>{12, 19, 20},
                      std::array<int, 3>{13, 20, 20}}) {
      const auto c = random_calibration(rng, dipoles, dims[0], dims[1], dims[2]);
      const std::vector<uint8_t> blob = encode(*c);
      ASSERT_EQ(blob.size(), encoded_size(*c));
      ASSERT_LE(blob.size(), FieldCalibration::kMaxBlobBytes);
      auto d = std::make_unique<FieldCalibration>();
      ASSERT_EQ(decode_calibration(blob.data(), blob.size(), *d), BlobStatus::kOk);
      EXPECT_EQ(d->calibration_id, c->calibration_id);
      ASSERT_EQ(d->dipole_count, dipoles);
      EXPECT_EQ(std::memcmp(d->dipoles, c->dipoles, sizeof(CalibrationDipole) * size_t(dipoles)), 0);
      ASSERT_EQ(d->grid_nodes(), c->grid_nodes());
      EXPECT_EQ(std::memcmp(d->grid_uT_m3, c->grid_uT_m3, 12u * size_t(c->grid_nodes())), 0);
      EXPECT_EQ(encode(*d), blob);  // and back to the same bytes
    }
  }
  EXPECT_LE(FieldCalibration::kMaxBlobBytes, 65536u);
}

TEST(CalibrationBlob, LayoutIsLittleEndianAsDocumented) {
  FieldCalibration c;
  c.calibration_id = 0x11223344u;
  c.dipole_count = 1;
  c.dipoles[0].moment_Am2[2] = 1.0f;  // 0x3F800000
  const std::vector<uint8_t> b = encode(c);
  ASSERT_EQ(b.size(), 32u + 24u + 4u);
  EXPECT_EQ(std::memcmp(b.data(), "MSCB", 4), 0);
  EXPECT_EQ(b[4], 1);
  EXPECT_EQ(b[5], 0);  // version 1
  EXPECT_EQ(b[6], 32);  // header bytes
  EXPECT_EQ(b[8], 24);  // payload: one dipole
  EXPECT_EQ(b[12], 0x44);
  EXPECT_EQ(b[15], 0x11);
  EXPECT_EQ(b[16], 1);  // dipole count
  const uint8_t one_le[4] = {0x00, 0x00, 0x80, 0x3F};
  EXPECT_EQ(std::memcmp(b.data() + 32 + 8, one_le, 4), 0);  // moment z
  const uint32_t crc = crc32_ieee(b.data(), b.size() - 4);
  EXPECT_EQ(b[b.size() - 4], crc & 0xFF);
  EXPECT_EQ(b[b.size() - 1], crc >> 24);
}

TEST(CalibrationBlob, EverySingleBitFlipIsRejectedAndLeavesTheOutputAlone) {
  std::mt19937_64 rng(5);
  const auto c = random_calibration(rng, 2, 2, 3, 4);
  const std::vector<uint8_t> blob = encode(*c);
  auto out = std::make_unique<FieldCalibration>();
  out->calibration_id = 0xDEADBEEF;
  for (size_t i = 0; i < blob.size(); ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      std::vector<uint8_t> bad = blob;
      bad[i] ^= static_cast<uint8_t>(1u << bit);
      size_t at = 12345;
      const BlobStatus st = decode_calibration(bad.data(), bad.size(), *out, &at);
      ASSERT_NE(st, BlobStatus::kOk) << "byte " << i << " bit " << bit;
      EXPECT_LT(at, bad.size());
      ASSERT_EQ(out->calibration_id, 0xDEADBEEFu);
    }
  }
}

TEST(CalibrationBlob, EveryTruncationAndExtensionIsRejected) {
  std::mt19937_64 rng(6);
  const auto c = random_calibration(rng, 1, 2, 2, 3);
  std::vector<uint8_t> blob = encode(*c);
  auto out = std::make_unique<FieldCalibration>();
  for (size_t n = 0; n < blob.size(); ++n) EXPECT_NE(decode_calibration(blob.data(), n, *out), BlobStatus::kOk);
  blob.push_back(0);
  EXPECT_EQ(decode_calibration(blob.data(), blob.size(), *out), BlobStatus::kBadSize);
  EXPECT_EQ(decode_calibration(nullptr, 100, *out), BlobStatus::kTooShort);
}

// Blobs that pass the CRC but break the rules inside: the checks behind it.
TEST(CalibrationBlob, WellFormedCrcButBadContentIsRejected) {
  std::mt19937_64 rng(7);
  const auto c = random_calibration(rng, 1, 2, 2, 3);
  const std::vector<uint8_t> blob = encode(*c);
  auto reseal = [](std::vector<uint8_t> b) {
    const uint32_t crc = crc32_ieee(b.data(), b.size() - 4);
    for (int i = 0; i < 4; ++i) b[b.size() - 4 + size_t(i)] = uint8_t(crc >> (8 * i));
    return b;
  };
  auto out = std::make_unique<FieldCalibration>();
  auto bad = blob;
  bad[4] = 2;  // version 2
  EXPECT_EQ(decode_calibration(reseal(bad).data(), bad.size(), *out), BlobStatus::kBadVersion);
  bad = blob;
  bad[16] = 9;  // 9 dipoles
  EXPECT_EQ(decode_calibration(reseal(bad).data(), bad.size(), *out), BlobStatus::kTooManyDipoles);
  bad = blob;
  bad[22] = 2;  // n_phi 2
  EXPECT_EQ(decode_calibration(reseal(bad).data(), bad.size(), *out), BlobStatus::kBadGrid);
  // Dimensions whose product overflows an int (253 x 4096 x 65280: the
  // fuzzer's regress-grid-product-overflow): refused, not undefined.
  bad = blob;
  const uint8_t dims_le[6] = {0xFD, 0x00, 0x00, 0x10, 0x00, 0xFF};
  std::memcpy(bad.data() + 18, dims_le, 6);
  EXPECT_EQ(decode_calibration(reseal(bad).data(), bad.size(), *out), BlobStatus::kBadGrid);
  bad = blob;
  bad[17 + 0] = 0;
  bad[16] = 2;  // counts disagree with the payload
  EXPECT_EQ(decode_calibration(reseal(bad).data(), bad.size(), *out), BlobStatus::kBadSize);
  bad = blob;
  const uint8_t nan_le[4] = {0x00, 0x00, 0xC0, 0x7F};
  std::memcpy(bad.data() + 32 + 24 + 4, nan_le, 4);  // a NaN in the grid
  size_t at = 0;
  EXPECT_EQ(decode_calibration(reseal(bad).data(), bad.size(), *out, &at), BlobStatus::kNonFinite);
  EXPECT_EQ(at, 32u + 24u + 4u);
  bad = blob;
  const uint8_t neg_le[4] = {0x00, 0x00, 0x80, 0xBF};  // r_min = -1
  std::memcpy(bad.data() + 24, neg_le, 4);
  EXPECT_EQ(decode_calibration(reseal(bad).data(), bad.size(), *out), BlobStatus::kBadGrid);
}

TEST(CalibrationBlob, FuzzedBytesNeverCrashOrDecodeGarbage) {
  std::mt19937_64 rng(8);
  const auto c = random_calibration(rng, 2, 3, 3, 3);
  const std::vector<uint8_t> blob = encode(*c);
  auto out = std::make_unique<FieldCalibration>();
  std::uniform_int_distribution<int> byte(0, 255);
  int ok = 0;
  for (int iter = 0; iter < 20000; ++iter) {
    std::vector<uint8_t> b;
    if (iter % 2 == 0) {
      b.resize(size_t(rng() % 600));
      for (auto& x : b) x = uint8_t(byte(rng));
      if (b.size() >= 8 && iter % 4 == 0) std::memcpy(b.data(), blob.data(), 8);  // plausible header start
    } else {
      b = blob;
      const int flips = 1 + int(rng() % 8);
      for (int k = 0; k < flips; ++k) b[rng() % b.size()] = uint8_t(byte(rng));
      if (rng() % 3 == 0) b.resize(rng() % (b.size() + 1));
    }
    if (decode_calibration(b.data(), b.size(), *out) == BlobStatus::kOk) {
      ++ok;
      EXPECT_EQ(b, blob);  // only the original (a no-op mutation) may pass
    }
  }
  EXPECT_LT(ok, 200);
}

TEST(CalibrationBlob, EncodeRefusesWhatTheFormatCannotHold) {
  FieldCalibration c;
  std::vector<uint8_t> buf(FieldCalibration::kMaxBlobBytes);
  size_t n = 0;
  c.dipole_count = 9;
  EXPECT_EQ(encode_calibration(c, buf.data(), buf.size(), &n), BlobStatus::kInvalidInput);
  c.dipole_count = 1;
  c.dipoles[0].moment_Am2[0] = std::nanf("");
  EXPECT_EQ(encode_calibration(c, buf.data(), buf.size(), &n), BlobStatus::kNonFinite);
  c.dipoles[0].moment_Am2[0] = 1.f;
  c.n_r = 30, c.n_theta = 30, c.n_phi = 30;  // 27,000 nodes
  c.r_min_m = 0.05f, c.r_max_m = 0.6f;
  EXPECT_EQ(encode_calibration(c, buf.data(), buf.size(), &n), BlobStatus::kInvalidInput);
  c.n_r = 2, c.n_theta = 2, c.n_phi = 3;
  EXPECT_EQ(encode_calibration(c, buf.data(), 10, &n), BlobStatus::kBufferTooSmall);
}

// Without a grid the tabulated field is the dipole sum.
TEST(TabulatedField, WithoutGridEqualsTheDipoles) {
  std::mt19937_64 rng(9);
  const auto c = random_calibration(rng, 3, 0, 0, 0);
  TabulatedField<double> t(c.get());
  MultiDipoleField<double> m;
  for (int d = 0; d < 3; ++d)
    m.add(DipoleField<double>(Vec3<double>(c->dipoles[d].moment_Am2[0], c->dipoles[d].moment_Am2[1], c->dipoles[d].moment_Am2[2]),
                              Vec3<double>(c->dipoles[d].centre_m[0], c->dipoles[d].centre_m[1], c->dipoles[d].centre_m[2])));
  std::normal_distribution<double> nd;
  for (int k = 0; k < 200; ++k) {
    const Vec3<double> r = Vec3<double>(nd(rng), nd(rng), nd(rng)).normalized() * (0.05 + 0.5 * (k / 200.0));
    const auto a = t.evaluate(r), b = m.evaluate(r);
    ASSERT_TRUE(a.valid);
    EXPECT_FALSE(a.tabulated);
    EXPECT_LT((a.field_uT - b.field_uT).norm(), 1e-12 * b.field_uT.norm());
  }
  EXPECT_FALSE(t.evaluate(Vec3<double>(0.01, 0, 0)).valid);  // inside min range
}

// The grid reproduces its node values exactly, and its derivative (chain rule
// through the spherical coordinates) matches central differences.
TEST(TabulatedField, GridHitsNodesAndItsDerivativeMatchesNumeric) {
  std::mt19937_64 rng(10);
  const auto c = random_calibration(rng, 1, 12, 19, 20);
  TabulatedField<double> t(c.get());
  FieldCalibration dip_only = *c;
  dip_only.n_r = dip_only.n_theta = dip_only.n_phi = 0;
  TabulatedField<double> d(&dip_only);
  for (int ir = 0; ir < c->n_r; ++ir)
    for (int it = 1; it + 1 < c->n_theta; ++it)
      for (int ip = 0; ip < c->n_phi; ip += 3) {
        const Vec3<double> p = TabulatedField<double>::node_position(*c, ir, it, ip) *
                                (ir + 1 == c->n_r ? 1 - 1e-12 : (ir == 0 ? 1 + 1e-12 : 1.0));
        const auto a = t.evaluate(p);
        ASSERT_TRUE(a.tabulated);
        const float* v = c->grid_uT_m3[c->node_index(ir, it, ip)];
        const Vec3<double> s = (a.field_uT - d.evaluate(p).field_uT) * std::pow(p.norm(), 3);
        EXPECT_NEAR(s.x(), v[0], 1e-9);
        EXPECT_NEAR(s.y(), v[1], 1e-9);
        EXPECT_NEAR(s.z(), v[2], 1e-9);
      }
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(0.06, 0.55);
  int checked = 0;
  for (int k = 0; k < 500; ++k) {
    const Vec3<double> dir = Vec3<double>(nd(rng), nd(rng), nd(rng)).normalized();
    const Vec3<double> r = dir * ud(rng);
    const auto a = t.evaluate(r);
    ASSERT_TRUE(a.valid && a.tabulated);
    const double h = 1e-7;
    Mat3<double> num;
    bool same_cell = true;
    for (int j = 0; j < 3; ++j) {
      Vec3<double> e = Vec3<double>::Zero();
      e(j) = h;
      num.col(j) = (t.evaluate(r + e).field_uT - t.evaluate(r - e).field_uT) / (2 * h);
      // Trilinear is only C0 across cells: compare where both sides share one.
      same_cell = same_cell && (t.evaluate(r + e).field_uT - 2 * a.field_uT + t.evaluate(r - e).field_uT).norm() <
                                   1e-3 * h * a.d_field_d_pos.norm();
    }
    if (!same_cell) continue;
    ++checked;
    EXPECT_LT((num - a.d_field_d_pos).norm(), 1e-5 * a.d_field_d_pos.norm() + 1e-6) << r.transpose();
  }
  EXPECT_GT(checked, 400);
  // Outside the grid's radii: the dipoles alone, and said so.
  EXPECT_FALSE(t.evaluate(Vec3<double>(0, 0, 0.7)).tabulated);
  EXPECT_FALSE(t.evaluate(Vec3<double>(0.04, 0, 0)).tabulated);
}

// What the MCU computes in float agrees with the host's double evaluation of
// the same blob to float precision.
TEST(TabulatedField, FloatLookupMatchesDoubleToFloatTolerance) {
  std::mt19937_64 rng(12);
  const auto c = random_calibration(rng, 3, 12, 19, 20);
  TabulatedField<double> td(c.get());
  TabulatedField<float> tf(c.get());
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(0.05, 0.6);
  double worst = 0;
  for (int k = 0; k < 5000; ++k) {
    const Vec3<double> r = Vec3<double>(nd(rng), nd(rng), nd(rng)).normalized() * ud(rng);
    const auto a = td.evaluate(r);
    const auto b = tf.evaluate(r.cast<float>());
    ASSERT_EQ(a.valid, b.valid);
    worst = std::max(worst, (a.field_uT - b.field_uT.cast<double>()).norm() / a.field_uT.norm());
  }
  EXPECT_LT(worst, 2e-5);
}

}  // namespace
}  // namespace magstride
