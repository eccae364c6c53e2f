// The sensor drivers against their register-level emulators: identity,
// configuration, burst reads, data-ready, and every error return.
#include <cmath>

#include <gtest/gtest.h>

#include "firmware/drivers/adis16470.h"
#include "firmware/drivers/emul/adis16470_emul.h"
#include "firmware/drivers/emul/lis3mdl_emul.h"
#include "firmware/drivers/lis3mdl.h"

namespace magstride {
namespace {

TEST(Adis16470, ChecksIdentityConfiguresAndBurstReads) {
  emul::Adis16470Emul e;
  Adis16470 d(e);
  ASSERT_EQ(d.init(4), SensorStatus::kOk);
  EXPECT_EQ(e.reg(Adis16470::kRegDecRate), 4);  // 2000 Hz / 5 = 400 Hz
  const float a[3] = {0.3f, -9.7f, 1.25f}, g[3] = {0.5f, -2.0f, 0.01f};
  e.set_sample(a, g);
  ImuReading r;
  ASSERT_EQ(d.read(r), SensorStatus::kOk);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r.accel_mps2[i], a[i], 0.5f * 0.00125f * 9.80665f);  // half an LSB
    EXPECT_NEAR(r.gyro_radps[i], g[i], 0.5f * 0.1f * 0.0174533f);
  }
  EXPECT_NEAR(r.temp_c, 25.f, 0.05f);
}

TEST(Adis16470, ReportsEveryFault) {
  emul::Adis16470Emul e;
  Adis16470 d(e);
  e.set_prod_id(0x4057);
  EXPECT_EQ(d.init(4), SensorStatus::kWrongId);
  e.set_prod_id(Adis16470::kProdId);
  e.fail_next_transfers(1);
  EXPECT_EQ(d.init(4), SensorStatus::kBusError);
  ASSERT_EQ(d.init(4), SensorStatus::kOk);
  const float a[3] = {0, 0, 9.8f}, g[3] = {0, 0, 0};
  ImuReading r;
  e.set_sample(a, g);
  e.corrupt_next_checksum();
  EXPECT_EQ(d.read(r), SensorStatus::kChecksum);
  e.set_sample(a, g);
  ASSERT_EQ(d.read(r), SensorStatus::kOk);
  EXPECT_EQ(d.read(r), SensorStatus::kStale);  // no new sample: the counter did not move
  e.set_sample(a, g);
  e.set_diag_stat(1u << 3);  // SPI communication error bit
  EXPECT_EQ(d.read(r), SensorStatus::kDeviceError);
  e.set_diag_stat(0);
  e.set_sample(a, g);
  e.set_link(false);
  EXPECT_EQ(d.read(r), SensorStatus::kBusError);
  e.set_link(true);
  EXPECT_EQ(d.read(r), SensorStatus::kOk);
  e.set_stuck(true);
  e.set_sample(a, g);
  EXPECT_EQ(d.read(r), SensorStatus::kStale);
}

TEST(Lis3mdl, ChecksIdentityConfiguresAndReadsOnDataReady) {
  emul::Lis3mdlEmul e;
  Lis3mdl d(e);
  ASSERT_EQ(d.init(), SensorStatus::kOk);
  EXPECT_EQ(e.reg(Lis3mdl::kRegCtrl1), Lis3mdl::kCtrl1UhpFastOdr);
  EXPECT_EQ(e.reg(Lis3mdl::kRegCtrl2), Lis3mdl::kCtrl2Fs16);
  EXPECT_EQ(e.reg(Lis3mdl::kRegCtrl3), Lis3mdl::kCtrl3Continuous);
  EXPECT_EQ(e.reg(Lis3mdl::kRegCtrl4), Lis3mdl::kCtrl4UhpZ);
  float b[3];
  bool sat = true;
  EXPECT_EQ(d.read(b, &sat), SensorStatus::kNoData);
  const float f[3] = {25.f, -40.f, 812.5f};
  e.set_field(f);
  ASSERT_EQ(d.read(b, &sat), SensorStatus::kOk);
  EXPECT_FALSE(sat);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(b[i], f[i], 0.5f * Lis3mdl::kUtPerLsb);
  EXPECT_EQ(d.read(b, &sat), SensorStatus::kNoData);  // consumed
  const float big[3] = {0.f, 2500.f, 0.f};
  e.set_field(big);
  ASSERT_EQ(d.read(b, &sat), SensorStatus::kOk);
  EXPECT_TRUE(sat);
  e.fail_next_transfers(1);
  EXPECT_EQ(d.read(b, &sat), SensorStatus::kBusError);
  e.set_who_am_i(0x3C);
  EXPECT_EQ(d.init(), SensorStatus::kWrongId);
}

}  // namespace
}  // namespace magstride
