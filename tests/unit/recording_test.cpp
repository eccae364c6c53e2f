// Recording CSV: strict reading with line numbers, atomic writing, and the
// quirks of the shared development data counted, never dropped.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

#include "common/pipeline/pipeline_defaults.h"
#include "common/protocol/sil_stream.h"
#include "host/recording/recording.h"
#include "tools/eval/evaluation.h"

namespace magstride::rec {
namespace {

std::string write_file(const std::string& name, const std::string& text) {
  const std::string p = ::testing::TempDir() + "/" + name;
  std::ofstream(p) << text;
  return p;
}

TEST(Csv, ReadsNumbersAndNan) {
  CsvTable t;
  std::string err;
  ASSERT_TRUE(read_csv(write_file("ok.csv", "a,b\n1.5,nan\n-2,3e0\n"), t, err)) << err;
  ASSERT_EQ(t.rows, 2u);
  EXPECT_DOUBLE_EQ(t.at(0, 0), 1.5);
  EXPECT_TRUE(std::isnan(t.at(0, 1)));
  EXPECT_EQ(t.col("b"), 1);
  EXPECT_EQ(t.col("zz"), -1);
}

TEST(Csv, ErrorsNameFileLineAndField) {
  CsvTable t;
  std::string err;
  EXPECT_FALSE(read_csv(write_file("bad1.csv", "a,b\n1,2\n3,x\n"), t, err));
  EXPECT_NE(err.find("bad1.csv:3: field 2 (b)"), std::string::npos) << err;
  EXPECT_FALSE(read_csv(write_file("bad2.csv", "a,b\n1,2,3\n"), t, err));
  EXPECT_NE(err.find(":2:"), std::string::npos) << err;
  EXPECT_FALSE(read_csv(write_file("bad3.csv", "a,b\n1\n"), t, err));
  EXPECT_NE(err.find("1 fields, header has 2"), std::string::npos) << err;
  EXPECT_FALSE(read_csv(write_file("empty.csv", ""), t, err));
  EXPECT_FALSE(read_csv("/nonexistent/file.csv", t, err));
  // A NUL ended the line's C string: "1,2" was kept and ",3" dropped.
  EXPECT_FALSE(read_csv(write_file("nul.csv", std::string("a,b\n0,1\n1,2\0,3\n", 15)), t, err));
  EXPECT_NE(err.find("nul.csv:3: NUL byte"), std::string::npos) << err;
}

TEST(Csv, WriterIsAtomic) {
  const std::string p = ::testing::TempDir() + "/atomic.csv";
  std::remove(p.c_str());
  std::string err;
  {
    CsvWriter w;
    ASSERT_TRUE(w.open(p, {"t_s", "x"}, {3, 2}, err));
    const double row[2] = {0.5, -1.25};
    w.row(row);
    // Destroyed without close(): the run failed, nothing must be left.
  }
  EXPECT_FALSE(std::ifstream(p).good());
  EXPECT_FALSE(std::ifstream(p + ".partial").good());
  CsvWriter w;
  ASSERT_TRUE(w.open(p, {"t_s", "x"}, {3, 2}, err));
  const double row[2] = {0.5, NAN};
  w.row(row);
  ASSERT_TRUE(w.close(err)) << err;
  std::ifstream f(p);
  std::string all((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_EQ(all, "t_s,x\n0.500,nan\n");
}

// Fixed notation writes every digit: 1e77 is 78 of them, which a 64-byte
// buffer cut to another number (the bench fuzzer's regress-long-number).
TEST(Csv, WriterKeepsLongNumbersWhole) {
  const std::string p = ::testing::TempDir() + "/long.csv";
  std::string err;
  CsvWriter w;
  ASSERT_TRUE(w.open(p, {"a", "b"}, {6, 0}, err));
  const double row[2] = {1e77, -3e300};
  w.row(row);
  ASSERT_TRUE(w.close(err)) << err;
  CsvTable t;
  ASSERT_TRUE(read_csv(p, t, err)) << err;
  ASSERT_EQ(t.rows, 1u);
  EXPECT_EQ(t.at(0, 0), 1e77);
  EXPECT_EQ(t.at(0, 1), -3e300);
}

TEST(Recording, SingleFootGoesToTheRightBootAndTwoFootPrefixesAreRead) {
  Recording r;
  std::string err;
  ASSERT_TRUE(load_recording(write_file("one.csv",
      "t_s,ax_mps2,ay_mps2,az_mps2,gx_radps,gy_radps,gz_radps\n0,0,0,9.8,0,0,0\n0.01,0,0,9.8,0,0,0\n"), r, err)) << err;
  EXPECT_FALSE(r.two_feet);
  EXPECT_TRUE(r.feet[1].present);
  EXPECT_FALSE(r.feet[0].present);
  EXPECT_FALSE(load_recording(write_file("noimu.csv", "t_s,x\n0,1\n1,2\n"), r, err));
  EXPECT_NE(err.find("no IMU columns"), std::string::npos);
}

// The development data's quirks (shared/data/README.md), counted exactly.
TEST(Recording, SharedDataQuirksAreCounted) {
  const std::string dir = MAGSTRIDE_TEST_DATA_DIR;
  Recording r;
  std::string err;
  if (!std::ifstream(dir + "/xio/short_walk.csv").good()) GTEST_SKIP() << "no shared data at " << dir;
  ASSERT_TRUE(load_recording(dir + "/xio/short_walk.csv", r, err)) << err;
  EXPECT_EQ(r.rows, 16539u);
  EXPECT_EQ(r.repeated_rows, 205u);  // the README: 205 rows repeat the previous row
  ASSERT_TRUE(load_recording(dir + "/openshoe/Measurement_100521_2.csv", r, err)) << err;
  size_t nan_mag = 0;
  for (const auto& m : r.feet[1].mag_uT) nan_mag += !m.allFinite();
  EXPECT_EQ(nan_mag, 498u);  // the README's table
  EXPECT_EQ(r.nan_imu_rows, 0u);
  ASSERT_TRUE(load_recording(dir + "/pyshoe_vicon/2017-11-22-11-22-03.csv", r, err)) << err;
  EXPECT_EQ(r.rows, 6490u);
  EXPECT_TRUE(r.feet[1].has_truth_pos);
  EXPECT_TRUE(r.has_sidecar);
}

}  // namespace
}  // namespace magstride::rec

namespace magstride {
namespace {

// Per-sensor parameter sets: matched by the sidecar's sensor model, refused
// with the file named when malformed, none for an unknown sensor.
TEST(SensorParams, MatchedByModelAndCheckedByName) {
  const std::string dir = ::testing::TempDir() + "/sensor_params_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  {
    std::ofstream f(dir + "/a.nav");
    f << "# test\nsensor_match = ACME-9\ninit_accel_bias_sigma = 0.04\nzupt_sigma = 0.02\n";
  }
  std::string path, err;
  std::vector<std::pair<std::string, double>> p;
  ASSERT_TRUE(eval::find_sensor_params(dir, "ACME-9 rev B, on the heel", path, p, err)) << err;
  EXPECT_EQ(path, dir + "/a.nav");
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p[0].first, "init_accel_bias_sigma");
  EXPECT_DOUBLE_EQ(p[0].second, 0.04);
  ASSERT_TRUE(eval::find_sensor_params(dir, "Other IMU", path, p, err)) << err;
  EXPECT_TRUE(path.empty());
  EXPECT_TRUE(p.empty());
  {
    std::ofstream f(dir + "/b.nav");
    f << "sensor_match = Other\nno_such_parameter = 1\n";
  }
  EXPECT_FALSE(eval::find_sensor_params(dir, "Other IMU", path, p, err));
  EXPECT_NE(err.find("b.nav: unknown parameter 'no_such_parameter'"), std::string::npos) << err;
  {
    // A value the parameter does not take is refused as --set refuses it.
    std::ofstream f(dir + "/b.nav");
    f << "sensor_match = Other\ngyro_clip = -9.1\n";
  }
  EXPECT_FALSE(eval::find_sensor_params(dir, "Other IMU", path, p, err));
  EXPECT_NE(err.find("b.nav: gyro_clip must be 0 (off) or a positive rate"), std::string::npos) << err;
  {
    std::ofstream f(dir + "/b.nav");
    f << "sensor_match = Other\naccel_clip_z = -62.5\n";
  }
  EXPECT_FALSE(eval::find_sensor_params(dir, "Other IMU", path, p, err));
  EXPECT_NE(err.find("b.nav: accel_clip_z must be 0 (off) or a positive specific force"), std::string::npos) << err;
  EXPECT_FALSE(eval::find_sensor_params(dir + "/missing", "Other IMU", path, p, err));
  std::filesystem::remove_all(dir);
}

// The magnetometer's sample instant travels in the SIL record (bytes 69-70)
// and in the recording (`r_mag_t_s`): what the fit needs to take both feet's
// poses when the reading was taken.
TEST(SilStream, RecordCarriesTheMagnetometerAge) {
  PipelineInput<float> in;
  in.time_us = 123456789;
  in.mag_valid = true;
  in.mag_uT = Vec3<float>(10.f, -20.f, 30.f);
  in.mag_age_us = 1234;
  uint8_t rec_bytes[SilHeader::kRecordBytes];
  encode_sil_record(in, rec_bytes);
  PipelineInput<float> out;
  ASSERT_TRUE(decode_sil_record(rec_bytes, out));
  EXPECT_EQ(out.time_us, in.time_us);
  EXPECT_TRUE(out.mag_valid);
  EXPECT_EQ(out.mag_age_us, 1234);
  in.mag_age_us = 100000;  // beyond u16: held at the most it can say
  encode_sil_record(in, rec_bytes);
  ASSERT_TRUE(decode_sil_record(rec_bytes, out));
  EXPECT_EQ(out.mag_age_us, 65535);
  rec_bytes[69] = rec_bytes[70] = 0;  // a file from before the field: taken at the record's time
  ASSERT_TRUE(decode_sil_record(rec_bytes, out));
  EXPECT_EQ(out.mag_age_us, 0);
  in.mag_valid = false;  // no reading, no age
  encode_sil_record(in, rec_bytes);
  ASSERT_TRUE(decode_sil_record(rec_bytes, out));
  EXPECT_EQ(out.mag_age_us, 0);
}

// The boot's geometry in a sidecar becomes the rocker ZUPT's lever; a
// malformed entry is an error that names it, never a silent plain ZUPT.
TEST(EvalSidecar, BootGeometryGivesTheForefootLever) {
  std::vector<std::pair<std::string, double>> p;
  std::string err;
  ASSERT_TRUE(eval::boot_params_from_sidecar(nlohmann::json::parse(R"({"sensor": {}})"), p, err));
  EXPECT_TRUE(p.empty());
  ASSERT_TRUE(eval::boot_params_from_sidecar(
      nlohmann::json::parse(R"({"boot": {"forefoot_in_imu_body_m": [0.14, 0, -0.07]}})"), p, err))
      << err;
  ASSERT_EQ(p.size(), 3u);
  EXPECT_EQ(p[0].first, "forefoot_lever_x");
  EXPECT_EQ(p[0].second, 0.14);
  EXPECT_EQ(p[2].first, "forefoot_lever_z");
  EXPECT_EQ(p[2].second, -0.07);
  for (const char* bad : {R"({"boot": {}})", R"({"boot": {"forefoot_in_imu_body_m": [0.1, 0]}})",
                          R"({"boot": {"forefoot_in_imu_body_m": [0.1, 0, "x"]}})",
                          R"({"boot": {"forefoot_in_imu_body_m": [2.0, 0, 0]}})"}) {
    p.clear();
    err.clear();
    EXPECT_FALSE(eval::boot_params_from_sidecar(nlohmann::json::parse(bad), p, err)) << bad;
    EXPECT_NE(err.find("boot.forefoot_in_imu_body_m"), std::string::npos) << err;
  }
}

// The header carries the boot's forefoot lever (bytes 64-75, since version
// 2), so that the firmware runs the rocker ZUPT as magstride-eval does.
TEST(SilStream, HeaderCarriesTheForefootLever) {
  SilHeader h;
  h.rate_hz = 400.f;
  h.mode = 3;
  h.records = 77;
  h.forefoot_lever_b_m[0] = 0.14f;
  h.forefoot_lever_b_m[2] = -0.07f;
  uint8_t b[SilHeader::kBytes];
  encode_sil_header(h, b);
  EXPECT_EQ(b[4] | (b[5] << 8), 3);
  EXPECT_EQ(b[6] | (b[7] << 8), 96);
  float x;
  std::memcpy(&x, b + 64, 4);  // little-endian host (x86-64, Cortex-M)
  EXPECT_EQ(x, 0.14f);
  std::memcpy(&x, b + 72, 4);
  EXPECT_EQ(x, -0.07f);
  SilHeader o;
  ASSERT_TRUE(decode_sil_header(b, sizeof b, o));
  EXPECT_EQ(o.forefoot_lever_b_m[0], 0.14f);
  EXPECT_EQ(o.forefoot_lever_b_m[1], 0.f);
  EXPECT_EQ(o.forefoot_lever_b_m[2], -0.07f);
  EXPECT_EQ(o.records, 77u);
  const PipelineConfig<float> cfg = sil_pipeline_config(o);
  for (const auto& foot : cfg.foot) EXPECT_EQ(foot.forefoot_lever_b_m, Vec3<float>(0.14f, 0.f, -0.07f));
  EXPECT_FALSE(decode_sil_header(b, 64, o));  // a version-1-sized buffer
  EXPECT_FALSE(decode_sil_header(b, 80, o));  // a version-2-sized buffer
  uint8_t v1[SilHeader::kBytes];
  for (uint8_t old_version : {1, 2}) {
    std::memcpy(v1, b, sizeof b);
    v1[4] = old_version;
    EXPECT_FALSE(decode_sil_header(v1, sizeof v1, o)) << int(old_version);
  }
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(v1, b, sizeof b);
  std::memcpy(v1 + 68, &nan, 4);
  EXPECT_FALSE(decode_sil_header(v1, sizeof v1, o));
}

// Bytes 76-93 (version 3) carry the clip repair: the gyro's level, the
// accelerometer's per axis, the longest run; zero levels are off, a zero run
// the default.
TEST(SilStream, HeaderCarriesTheClipRepair) {
  SilHeader h;
  h.rate_hz = 200.f;
  h.gyro_clip_radps = 9.1f;
  h.accel_clip_mps2[1] = 62.5f;
  h.accel_clip_mps2[2] = 62.5f;
  h.clip_max_run = 12;
  uint8_t b[SilHeader::kBytes];
  encode_sil_header(h, b);
  float x;
  std::memcpy(&x, b + 76, 4);  // little-endian host (x86-64, Cortex-M)
  EXPECT_EQ(x, 9.1f);
  std::memcpy(&x, b + 84, 4);
  EXPECT_EQ(x, 62.5f);
  EXPECT_EQ(b[92] | (b[93] << 8), 12);
  SilHeader o;
  ASSERT_TRUE(decode_sil_header(b, sizeof b, o));
  EXPECT_EQ(o.gyro_clip_radps, 9.1f);
  EXPECT_EQ(o.accel_clip_mps2[0], 0.f);
  EXPECT_EQ(o.accel_clip_mps2[2], 62.5f);
  EXPECT_EQ(o.clip_max_run, 12);
  PipelineConfig<float> cfg = sil_pipeline_config(o);
  for (const auto& foot : cfg.foot) {
    EXPECT_EQ(foot.clip.gyro_radps, 9.1f);  // the float magstride-eval gets from 9.1
    EXPECT_EQ(foot.clip.accel_mps2, Vec3<float>(0.f, 62.5f, 62.5f));
    EXPECT_EQ(foot.clip.max_run, 12);
  }
  std::memset(b + 76, 0, 18);
  ASSERT_TRUE(decode_sil_header(b, sizeof b, o));
  cfg = sil_pipeline_config(o);
  const PipelineConfig<float> defaults = cast_config<float>(default_pipeline_config(200.0, 0.0));
  for (int f = 0; f < kFootCount; ++f) {
    EXPECT_EQ(cfg.foot[f].clip.gyro_radps, 0.f);
    EXPECT_EQ(cfg.foot[f].clip.accel_mps2, Vec3<float>::Zero());
    EXPECT_EQ(cfg.foot[f].clip.max_run, defaults.foot[f].clip.max_run);
  }
  uint8_t bad[SilHeader::kBytes];
  std::memcpy(bad, b, sizeof b);
  bad[92] = ClipRepair<float>::kMaxRun + 1;  // longer than the repair can hold
  EXPECT_FALSE(decode_sil_header(bad, sizeof bad, o));
  for (int at : {76, 80, 84, 88}) {
    for (float v : {-1.f, std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
      std::memcpy(bad, b, sizeof b);
      std::memcpy(bad + at, &v, 4);
      EXPECT_FALSE(decode_sil_header(bad, sizeof bad, o)) << at << " " << v;
    }
  }
}

TEST(Recording, MagnetometerInstantGivesTheReadingsAge) {
  const std::string dir = ::testing::TempDir() + "/magtime_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/two.csv";
  {
    std::ofstream f(path);
    f << "t_s,r_ax_mps2,r_ay_mps2,r_az_mps2,r_gx_radps,r_gy_radps,r_gz_radps,r_mx_uT,r_my_uT,r_mz_uT,r_mag_t_s\n";
    f << "0.0025,0,0,9.8,0,0,0,1,2,3,0.0011\n";
    f << "0.0050,0,0,9.8,0,0,0,nan,nan,nan,nan\n";
    f << "0.0075,0,0,9.8,0,0,0,1,2,3,0.0075\n";
  }
  rec::Recording r;
  std::string err;
  ASSERT_TRUE(rec::load_recording(path, r, err)) << err;
  ASSERT_TRUE(r.feet[1].has_mag_time);
  EXPECT_EQ(rec::mag_age_us(r, 0), 1400);
  EXPECT_EQ(rec::mag_age_us(r, 1), 0);
  EXPECT_EQ(rec::mag_age_us(r, 2), 0);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace magstride

namespace magstride::rec {
namespace {

// A row stamped a little before the last accepted one is dropped by the
// pipeline's sample screen; the evaluation must skip the same rows when it
// files outputs by row, also
// after times 10, 20, 15, 18 ms (18 follows 15 but not 20). Every other row
// keeps the estimate of a recording without those rows.
TEST(Recording, BackwardRowsLeaveTheOtherRowsWhereTheyBelong) {
  auto csv = [](bool glitch) {
    std::string s = "t_s,ax_mps2,ay_mps2,az_mps2,gx_radps,gy_radps,gz_radps\n";
    char line[160];
    for (int k = 0; k < 400; ++k) {
      const double t = 0.01 * k;
      // Still for 1.5 s (the alignment), then turning about z.
      const double wz = t < 1.5 ? 0.0 : 0.5 + 0.1 * std::sin(7 * t);
      std::snprintf(line, sizeof line, "%.6f,0.1,-0.2,9.8,0,0,%.6f\n", t, wz);
      s += line;
      if (glitch && k == 250) s += "2.495000,0.1,-0.2,9.8,0,0,3.0\n2.498000,0.1,-0.2,9.8,0,0,3.0\n";
    }
    return s;
  };
  Recording clean, glitched;
  std::string err;
  ASSERT_TRUE(load_recording(write_file("rows_clean.csv", csv(false)), clean, err)) << err;
  ASSERT_TRUE(load_recording(write_file("rows_glitch.csv", csv(true)), glitched, err)) << err;
  ASSERT_EQ(glitched.rows, clean.rows + 2);
  eval::EvalOptions opt;
  eval::EvalResult a, b;
  ASSERT_TRUE(eval::evaluate(clean, opt, a, err)) << err;
  ASSERT_TRUE(eval::evaluate(glitched, opt, b, err)) << err;
  const auto& ya = a.feet[1].yaw_nav_rad;
  const auto& yb = b.feet[1].yaw_nav_rad;
  int compared = 0;
  for (size_t k = 0; k + 30 < ya.size(); ++k) {  // the last look-ahead carries forward
    const size_t kb = k <= 250 ? k : k + 2;
    EXPECT_EQ(ya[k], yb[kb]) << "row " << k;
    compared += ya[k] != 0.0;
  }
  EXPECT_GT(compared, 150);
  EXPECT_EQ(b.feet[1].counters.negative_dt, 2u);
}

}  // namespace
}  // namespace magstride::rec
