// A real recording replayed through the firmware (the SIL stream, the
// emulated drivers, the app, as both ports run it) must be navigated with the
// parameters magstride-eval gives it. The PyShoe 3DM-GX5-25 clips its gyro in
// the swing and its accelerometer at heel strike
// (tools/params/nav/3dm-gx5-25.nav): the stream's header carries the clip
// repair, and the firmware repairs the same runs the evaluation does.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "common/pipeline/pipeline_defaults.h"
#include "common/protocol/sil_stream.h"
#include "firmware/app/nav_app.h"
#include "firmware/app/sil_source.h"
#include "host/recording/recording.h"
#include "tests/support/memory_reader.h"
#include "tools/eval/evaluation.h"

namespace magstride {
namespace {

// A fast-session trial whose gyro and accelerometer both clip (right foot;
// docs/navigation.md, "Gyro clipping", "Accelerometer clipping").
const char* kTrial = "pyshoe_vicon/2017-11-27-11-22-22.csv";

std::vector<uint8_t> pack(const std::string& csv, const std::string& extra) {
  const std::string bin = ::testing::TempDir() + "/sil_replay_" + std::to_string(::getpid()) + ".bin";
  const std::string cmd = std::string(MAGSTRIDE_SILPACK_EXE) + " " + csv + " -o " + bin + extra + " 2>/dev/null";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream f(bin, std::ios::binary);
  std::vector<uint8_t> d((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::remove(bin.c_str());
  return d;
}

struct Replay {
  ClipCounters clip, accel_clip;
  uint32_t samples = 0;
  Vec3<float> end = Vec3<float>::Zero();
};

Replay replay(const std::vector<uint8_t>& stream) {
  Replay r;
  SilHeader h;
  if (!decode_sil_header(stream.data(), stream.size(), h)) {
    ADD_FAILURE() << "bad header";
    return r;
  }
  const std::vector<uint8_t> records(stream.begin() + SilHeader::kBytes, stream.end());
  testing::MemoryReader reader(records);
  SilSensorSource source(&reader, static_cast<uint32_t>(1e6f / h.rate_hz + 0.5f), nullptr);
  PipelineConfig<float> cfg = sil_pipeline_config(h);
  cfg.relpose.fit_in_step = false;
  NavApp app(cfg, AppOptions(), &source);
  EXPECT_EQ(source.init(), 0);
  while (app.cycle()) app.background();
  EXPECT_FALSE(source.stream_error());
  r.clip = app.pipeline().foot(kRightFoot).gyro_clip_counters();
  r.accel_clip = app.pipeline().foot(kRightFoot).accel_clip_counters();
  r.samples = app.samples();
  r.end = app.pipeline().foot(kRightFoot).state().pos_n_m;
  return r;
}

TEST(SilReplay, ClippedReadingsAreRepairedInTheFirmwareAsInTheEvaluation) {
  const std::string csv = std::string(MAGSTRIDE_TEST_DATA_DIR) + "/" + kTrial;
  if (!std::filesystem::exists(csv)) GTEST_SKIP() << csv << " not here";
  rec::Recording rec;
  std::string err;
  ASSERT_TRUE(rec::load_recording(csv, rec, err)) << err;
  eval::EvalOptions opt;
  opt.sensor_params_dir = std::string(MAGSTRIDE_SOURCE_DIR) + "/tools/params/nav";
  // The levels the evaluation takes from the sensor's .nav.
  std::vector<std::pair<std::string, double>> params;
  std::string nav_path;
  ASSERT_TRUE(eval::recording_params(rec, opt.sensor_params_dir, params, nav_path, err)) << err;
  double gyro = 0, accel[3] = {0, 0, 0};
  for (const auto& [name, value] : params) {
    if (name == "gyro_clip") gyro = value;
    if (name == "accel_clip_x") accel[0] = value;
    if (name == "accel_clip_y") accel[1] = value;
    if (name == "accel_clip_z") accel[2] = value;
  }
  ASSERT_GT(gyro, 0.0) << nav_path;

  const std::vector<uint8_t> stream = pack(csv, " --mode classical");
  SilHeader h;
  ASSERT_TRUE(decode_sil_header(stream.data(), stream.size(), h));
  EXPECT_EQ(h.gyro_clip_radps, float(gyro));
  for (int i = 0; i < 3; ++i) EXPECT_EQ(h.accel_clip_mps2[i], float(accel[i])) << i;
  // The .nav leaves the longest run at its default, which sil-pack writes
  // as eval converts it (80 ms at 200 Hz).
  EXPECT_EQ(h.clip_max_run, 16);
  const PipelineConfig<float> cfg = sil_pipeline_config(h);
  EXPECT_EQ(cfg.foot[kRightFoot].clip.gyro_radps, float(gyro));
  EXPECT_EQ(cfg.foot[kRightFoot].clip.max_run, 16);  // 80 ms at 200 Hz

  eval::EvalResult ev;
  ASSERT_TRUE(eval::evaluate(rec, opt, ev, err)) << err;
  const ClipCounters& want = ev.feet[kRightFoot].gyro_clip;
  const ClipCounters& want_accel = ev.feet[kRightFoot].accel_clip;
  ASSERT_GT(want.runs_repaired, 10u);
  ASSERT_GT(want_accel.runs_repaired, 0u);

  const Replay fw = replay(stream);
  EXPECT_EQ(fw.samples, rec.rows);
  // The drivers' LSBs move readings by less than the plateaus' margin over
  // the clip levels, so the same runs are found; where the cubic passes a
  // reading by less than an LSB, the raised count may differ by a sample or
  // two.
  const auto near = [](uint32_t a, uint32_t b) { return (a > b ? a - b : b - a) <= 1 + b / 20; };
  EXPECT_EQ(fw.clip.runs_repaired, want.runs_repaired);
  EXPECT_EQ(fw.clip.runs_passed, want.runs_passed);
  EXPECT_PRED2(near, fw.clip.samples_raised, want.samples_raised);
  EXPECT_EQ(fw.accel_clip.runs_repaired, want_accel.runs_repaired);
  EXPECT_EQ(fw.accel_clip.runs_passed, want_accel.runs_passed);
  EXPECT_PRED2(near, fw.accel_clip.samples_raised, want_accel.samples_raised);

  // With the fields zeroed the stream runs without the repair and ends
  // elsewhere: the header is what carries it.
  std::vector<uint8_t> old = stream;
  std::memset(old.data() + 76, 0, 18);
  const Replay off = replay(old);
  EXPECT_EQ(off.clip.runs_repaired, 0u);
  EXPECT_EQ(off.accel_clip.runs_repaired, 0u);
  EXPECT_GT((off.end - fw.end).norm(), 0.005f) << "the repair moved the end by less than 5 mm";
}

}  // namespace
}  // namespace magstride
