// The sample screen's rule, case by case, and the pipeline with bad samples
// and broken numbers: nothing non-finite ever leaves it.
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/pipeline/nav_pipeline.h"
#include "common/pipeline/pipeline_defaults.h"
#include "host/recording/recording.h"
#include "tests/support/simulate.h"

namespace magstride {
namespace {

using V = SampleVerdict;

ImuSample<float> sample(int64_t t_us, float az = 9.8f) {
  ImuSample<float> s;
  s.time_us = t_us;
  s.accel_b_mps2 = Vec3<float>(0.1f, -0.2f, az);
  s.gyro_b_radps = Vec3<float>(0.01f, 0.f, -0.02f);
  return s;
}

constexpr int64_t kP = 2500;  // 400 Hz

TEST(SampleScreen, RegularSamplesPass) {
  SampleScreen<float> s;
  for (int k = 0; k < 100; ++k) EXPECT_EQ(s.apply(sample(k * kP)), V::kAccepted);
  EXPECT_EQ(s.counters().total(), 0u);
}

TEST(SampleScreen, NonFiniteAndBeyondFullScaleValuesAreDroppedAndTheTimeGoesOn) {
  SampleScreen<float> s;
  EXPECT_EQ(s.apply(sample(0)), V::kAccepted);
  ImuSample<float> a = sample(kP);
  a.accel_b_mps2.y() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(s.apply(a), V::kNonFinite);
  ImuSample<float> g = sample(2 * kP);
  g.gyro_b_radps.z() = -std::numeric_limits<float>::infinity();
  EXPECT_EQ(s.apply(g), V::kNonFinite);
  EXPECT_EQ(s.apply(sample(3 * kP, 1e30f)), V::kBeyondFullScale);
  ImuSample<float> w = sample(4 * kP);
  w.gyro_b_radps.x() = 70.5f;
  EXPECT_EQ(s.apply(w), V::kBeyondFullScale);
  // At the full scale itself: a saturated reading, not a bad one.
  EXPECT_EQ(s.apply(sample(5 * kP, 420.f)), V::kAccepted);
  EXPECT_EQ(s.counters().non_finite, 2u);
  EXPECT_EQ(s.counters().beyond_full_scale, 2u);
  EXPECT_EQ(s.counters().time_rebases, 0u);
}

TEST(SampleScreen, RepeatedAndSlightlyEarlyTimesAreDroppedWithoutARestart) {
  SampleScreen<float> s;
  EXPECT_EQ(s.apply(sample(10000)), V::kAccepted);
  EXPECT_EQ(s.apply(sample(20000)), V::kAccepted);
  EXPECT_EQ(s.apply(sample(20000)), V::kRepeatedTime);
  EXPECT_EQ(s.apply(sample(15000)), V::kTimeBackwards);
  // Continues from 15 ms but not from 20: still early, dropped, no rebase.
  EXPECT_EQ(s.apply(sample(18000)), V::kTimeBackwards);
  EXPECT_EQ(s.apply(sample(22500)), V::kAccepted);
  EXPECT_EQ(s.counters().repeated_time, 1u);
  EXPECT_EQ(s.counters().time_backwards, 2u);
  EXPECT_EQ(s.counters().time_rebases, 0u);
}

TEST(SampleScreen, OneRowStampedFarOffIsAGlitch) {
  for (const int64_t off : {int64_t(1e15), int64_t(-1e15), int64_t(60000)}) {
    SampleScreen<float> s;
    for (int k = 0; k < 10; ++k) ASSERT_EQ(s.apply(sample(k * kP)), V::kAccepted);
    EXPECT_EQ(s.apply(sample(10 * kP + off)), off > 0 ? V::kTimeJump : V::kTimeBackwards) << off;
    EXPECT_EQ(s.apply(sample(11 * kP)), V::kAccepted) << off;
    EXPECT_EQ(s.counters().time_rebases, 0u);
    EXPECT_EQ(s.counters().dropped(), 1u);
  }
}

TEST(SampleScreen, AGapOrAClockResetRestartsAfterOneDroppedSample) {
  for (const int64_t off : {int64_t(3000000), int64_t(-7000000)}) {
    SampleScreen<float> s;
    for (int k = 0; k < 10; ++k) ASSERT_EQ(s.apply(sample(k * kP)), V::kAccepted);
    EXPECT_FALSE(accepted(s.apply(sample(10 * kP + off))));
    const ImuSample<float> next = sample(11 * kP + off);
    EXPECT_EQ(s.classify(next), V::kAcceptedAfterGap);
    EXPECT_EQ(s.apply(next), V::kAcceptedAfterGap) << off;
    EXPECT_EQ(s.apply(sample(12 * kP + off)), V::kAccepted) << off;
    EXPECT_EQ(s.counters().time_rebases, 1u);
  }
}

TEST(SampleScreen, StampsNearTheEndsOfInt64AreNeverAccepted) {
  // Beyond +-2^62 us: refused, and never a new time base, so that no two
  // accepted stamps differ by more than int64_t holds.
  SampleScreen<float> s;
  EXPECT_EQ(s.apply(sample(INT64_MIN + 5)), V::kTimeJump);
  EXPECT_EQ(s.apply(sample(INT64_MIN + 5 + kP)), V::kTimeJump);
  EXPECT_EQ(s.apply(sample(1000)), V::kAccepted);
  EXPECT_EQ(s.apply(sample(INT64_MAX)), V::kTimeJump);
  EXPECT_EQ(s.apply(sample(INT64_MAX - 3)), V::kTimeJump);
  EXPECT_EQ(s.apply(sample(INT64_MIN)), V::kTimeJump);
  EXPECT_EQ(s.apply(sample(1000 + kP)), V::kAccepted);
  EXPECT_EQ(s.counters().time_rebases, 0u);
  // Just inside: a clock reset far back is still one.
  EXPECT_EQ(s.apply(sample(-(int64_t(1) << 62))), V::kTimeBackwards);
  EXPECT_EQ(s.apply(sample(-(int64_t(1) << 62) + kP)), V::kAcceptedAfterGap);
}

TEST(SampleScreen, AnAnnouncedOutageIsNotABadSample) {
  SampleScreen<float> s;
  EXPECT_EQ(s.apply(sample(0)), V::kAccepted);
  s.note_outage();
  EXPECT_EQ(s.apply(sample(5000000)), V::kAccepted);
  EXPECT_EQ(s.counters().total(), 0u);
}

TEST(SampleScreen, ClassifyChangesNothing) {
  SampleScreen<float> s;
  ASSERT_EQ(s.apply(sample(0)), V::kAccepted);
  const ImuSample<float> far = sample(int64_t(1e12));
  EXPECT_EQ(s.classify(far), V::kTimeJump);
  EXPECT_EQ(s.classify(far), V::kTimeJump);
  EXPECT_EQ(s.counters().total(), 0u);
  EXPECT_EQ(s.apply(sample(kP)), V::kAccepted);
}

TEST(SampleScreen, MagnetometerReadingsNotFiniteOrBeyondFullScaleAreRefused) {
  SampleScreen<float> s;
  EXPECT_TRUE(s.apply_mag(Vec3<float>(40.f, -12.f, 300.f)));
  EXPECT_FALSE(s.apply_mag(Vec3<float>(std::numeric_limits<float>::quiet_NaN(), 0.f, 0.f)));
  EXPECT_FALSE(s.apply_mag(Vec3<float>(0.f, 6000.f, 0.f)));
  EXPECT_EQ(s.counters().mag_rejected, 2u);
}

// ---------------------------------------------------------------------------
// The pipeline on a simulated two-foot walk.

struct Walk {
  rec::Recording rec;
  std::vector<PipelineInput<float>> inputs;
};

const Walk& walk() {
  static Walk w = [] {
    Walk x;
    std::string err;
    EXPECT_TRUE(rec::load_recording(testing::simulate("straight59", 7), x.rec, err)) << err;
    for (size_t k = 0; k < x.rec.rows; ++k) {
      PipelineInput<float> in;
      in.time_us = x.rec.time_us[k];
      for (int f = 0; f < kFootCount; ++f) {
        in.imu[f].time_us = x.rec.time_us[k];
        in.imu[f].accel_b_mps2 = x.rec.feet[f].accel_mps2[k].cast<float>();
        in.imu[f].gyro_b_radps = x.rec.feet[f].gyro_radps[k].cast<float>();
      }
      in.mag_valid = x.rec.feet[1].has_mag && !x.rec.feet[1].mag_uT[k].hasNaN();
      if (in.mag_valid) in.mag_uT = x.rec.feet[1].mag_uT[k].cast<float>();
      x.inputs.push_back(in);
    }
    return x;
  }();
  return w;
}

PipelineConfig<float> config(CorrectionMode mode) {
  PipelineConfig<double> d = default_pipeline_config(400.0, 52.23 * M_PI / 180.0);
  d.relpose.mode = mode;
  return cast_config<float>(d);
}

bool finite(const NavState<float>& s) {
  return s.pos_n_m.allFinite() && s.vel_n_mps.allFinite() && s.q_nav_from_body.coeffs().allFinite() &&
         s.accel_bias_b_mps2.allFinite() && s.gyro_bias_b_radps.allFinite();
}

struct PipelineRun {
  Vec3<float> end[kFootCount];
  SampleScreenCounters screen[kFootCount];
  uint32_t resets[kFootCount] = {0, 0}, non_finite_states[kFootCount] = {0, 0};
  size_t non_finite_outputs = 0, outputs = 0;
};

// Runs the pipeline over `inputs`; `before_step(k, nav)` may break its
// numbers first.
template <typename Hook>
PipelineRun run(const std::vector<PipelineInput<float>>& inputs, const PipelineConfig<float>& cfg, Hook before_step) {
  auto pipeline = std::make_unique<NavPipeline<float>>(cfg);  // large: not on the stack
  NavPipeline<float>& nav = *pipeline;
  PipelineRun r;
  for (size_t k = 0; k < inputs.size(); ++k) {
    before_step(k, nav);
    const PipelineOutput<float> o = nav.step(inputs[k]);
    for (int f = 0; f < kFootCount; ++f) {
      ++r.outputs;
      if (!finite(o.foot[f].state)) ++r.non_finite_outputs;
    }
  }
  for (int f = 0; f < kFootCount; ++f) {
    r.end[f] = nav.foot(f).state().pos_n_m;
    r.screen[f] = nav.screen(f).counters();
    r.resets[f] = nav.numeric_resets(f);
    r.non_finite_states[f] = nav.non_finite_outputs(f);
  }
  return r;
}

PipelineRun run(const std::vector<PipelineInput<float>>& inputs, const PipelineConfig<float>& cfg) {
  return run(inputs, cfg, [](size_t, NavPipeline<float>&) {});
}

TEST(BadSamples, EveryKindAtRandomPlacesIsCountedAndNothingNonFiniteLeaves) {
  const Walk& w = walk();
  ASSERT_GT(w.inputs.size(), 20000u);
  for (const CorrectionMode mode : {CorrectionMode::kClassical, CorrectionMode::kFused}) {
    PipelineConfig<float> cfg = config(mode);
    if (mode != CorrectionMode::kClassical) {
      // The magnet geometry from the simulator's sidecar.
      const auto& sc = w.rec.sidecar;
      ASSERT_TRUE(w.rec.has_sidecar);
      auto vec = [](const nlohmann::json& j) { return Vec3<float>(j[0].get<float>(), j[1].get<float>(), j[2].get<float>()); };
      cfg.relpose.magnet_pos_left_body_m = vec(sc["magnet"]["position_in_imu_body_m"]);
      cfg.relpose.C_left_body_from_magnet =
          quat_from_two_unit_vectors<float>(Vec3<float>::UnitZ(), vec(sc["magnet"]["axis_in_imu_body"]).normalized())
              .toRotationMatrix();
      cfg.relpose.magnet_moment_Am2 = sc["magnet"]["moment_Am2"].get<float>();
      cfg.relpose.magnetometer_pos_right_body_m = vec(sc["magnetometer"]["position_in_imu_body_m"]);
    }
    const PipelineRun clean = run(w.inputs, cfg);
    ASSERT_EQ(clean.non_finite_outputs, 0u);
    ASSERT_EQ(clean.screen[0].total() + clean.screen[1].total(), 0u);

    // Nine kinds, 10 of each, at distinct rows at least 8 apart (fixed seed).
    std::mt19937 rng(22);
    std::vector<PipelineInput<float>> bad = w.inputs;
    std::vector<int> used(bad.size(), 0);
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    uint32_t want_non_finite[2] = {0, 0}, want_beyond[2] = {0, 0}, want_repeat[2] = {0, 0}, want_back[2] = {0, 0},
             want_jump[2] = {0, 0}, want_mag = 0;
    std::uniform_int_distribution<size_t> row(2000, bad.size() - 500);
    for (int kind = 0; kind < 9; ++kind) {
      for (int n = 0; n < 10; ++n) {
        size_t k = row(rng);
        while (used[k]) k = row(rng);
        for (size_t j = k - 8; j <= k + 8; ++j) used[j] = 1;
        const int f = int(rng() % 2);
        PipelineInput<float>& in = bad[k];
        switch (kind) {
          case 0: in.imu[f].accel_b_mps2[int(rng() % 3)] = nan; ++want_non_finite[f]; break;
          case 1: in.imu[f].gyro_b_radps[int(rng() % 3)] = -inf; ++want_non_finite[f]; break;
          case 2: in.imu[f].accel_b_mps2[int(rng() % 3)] = 1e30f; ++want_beyond[f]; break;
          case 3: in.imu[f].gyro_b_radps[int(rng() % 3)] = 500.f; ++want_beyond[f]; break;
          case 4: in.imu[f].time_us = bad[k - 1].imu[f].time_us; ++want_repeat[f]; break;
          case 5: in.imu[f].time_us -= 4000; ++want_back[f]; break;
          case 6: in.imu[f].time_us += int64_t(1e15); ++want_jump[f]; break;
          case 7: in.mag_valid = true; in.mag_uT = Vec3<float>(nan, 1.f, 2.f); ++want_mag; break;
          case 8: in.mag_valid = true; in.mag_uT = Vec3<float>(1e7f, 1.f, 2.f); ++want_mag; break;
        }
      }
    }
    const PipelineRun r = run(bad, cfg);
    EXPECT_EQ(r.non_finite_outputs, 0u) << "of " << r.outputs;
    for (int f = 0; f < kFootCount; ++f) {
      EXPECT_EQ(r.screen[f].non_finite, want_non_finite[f]) << f;
      EXPECT_EQ(r.screen[f].beyond_full_scale, want_beyond[f]) << f;
      EXPECT_EQ(r.screen[f].repeated_time, want_repeat[f]) << f;
      EXPECT_EQ(r.screen[f].time_backwards, want_back[f]) << f;
      EXPECT_EQ(r.screen[f].time_jumps, want_jump[f]) << f;
      EXPECT_EQ(r.screen[f].time_rebases, 0u) << f;
      EXPECT_EQ(r.resets[f], 0u) << f;
    }
    EXPECT_EQ(r.screen[1].mag_rejected, want_mag);
    // 80 of ~47,000 samples dropped, each spanned by the next step: the
    // feet end where the clean run's did, within centimetres.
    for (int f = 0; f < kFootCount; ++f)
      EXPECT_LT((r.end[f] - clean.end[f]).head<2>().norm(), 0.05f)
          << "mode " << int(mode) << " foot " << f << " clean " << clean.end[f].transpose() << " bad "
          << r.end[f].transpose();
  }
}

TEST(NumericGuard, ANonFiniteCovarianceRestartsTheFootAndNothingNonFiniteLeaves) {
  const Walk& w = walk();
  const PipelineConfig<float> cfg = config(CorrectionMode::kClassical);
  const PipelineRun clean = run(w.inputs, cfg);
  const PipelineRun r = run(w.inputs, cfg, [](size_t k, NavPipeline<float>& nav) {
    if (k == 9000) nav.mutable_foot(kRightFoot).mutable_filter().covariance()(4, 4) = std::numeric_limits<float>::quiet_NaN();
  });
  EXPECT_EQ(r.non_finite_outputs, 0u);
  EXPECT_EQ(r.resets[kRightFoot], 1u);
  EXPECT_EQ(r.non_finite_states[kRightFoot], 1u);
  EXPECT_EQ(r.resets[kLeftFoot], 0u);
  // Restarted at its next stance, placed by the other foot as after an
  // outage: a stride's uncertainty in position, and in heading the stride-
  // to-stride spread of the feet's relative heading (2.6 deg here, which
  // the rest of the walk turns into 2.6 m: the same end as a 2.5 ms outage
  // at that row). Then the foot tracks on: not a lost track.
  std::vector<PipelineInput<float>> outage = w.inputs;
  outage[9000].imu_valid[kRightFoot] = false;
  const PipelineRun cut = run(outage, cfg);
  EXPECT_LT((r.end[kRightFoot] - cut.end[kRightFoot]).head<2>().norm(), 0.05f)
      << cut.end[kRightFoot].transpose() << " vs " << r.end[kRightFoot].transpose();
  EXPECT_LT((r.end[kRightFoot] - clean.end[kRightFoot]).head<2>().norm(), 3.f)
      << clean.end[kRightFoot].transpose() << " vs " << r.end[kRightFoot].transpose();
}

TEST(NumericGuard, ALostPositiveDefinitenessRestartsTheFoot) {
  const Walk& w = walk();
  const PipelineConfig<float> cfg = config(CorrectionMode::kClassical);
  const PipelineRun r = run(w.inputs, cfg, [](size_t k, NavPipeline<float>& nav) {
    if (k != 12000) return;
    auto& P = nav.mutable_foot(kLeftFoot).mutable_filter().covariance();
    const float c = 3.f * std::sqrt(P(0, 0) * P(1, 1));
    P(0, 1) = P(1, 0) = c;  // a correlation of 3
  });
  EXPECT_EQ(r.resets[kLeftFoot], 1u);
  EXPECT_EQ(r.non_finite_states[kLeftFoot], 0u);
  EXPECT_EQ(r.non_finite_outputs, 0u);
}

TEST(NumericGuard, CatchesWhatAScreenOpenedWideLetsThrough) {
  // The screen's full scales at infinity: a 1e30 specific force reaches the
  // strapdown; the guard must stop what it makes of it.
  const Walk& w = walk();
  PipelineConfig<float> cfg = config(CorrectionMode::kClassical);
  for (auto& s : cfg.screen) s.accel_full_scale_mps2 = std::numeric_limits<float>::infinity();
  std::vector<PipelineInput<float>> bad = w.inputs;
  bad[15000].imu[kRightFoot].accel_b_mps2.x() = 1e30f;
  const PipelineRun r = run(bad, cfg);
  EXPECT_EQ(r.non_finite_outputs, 0u);
  EXPECT_GE(r.resets[kRightFoot], 1u);
  EXPECT_EQ(r.resets[kLeftFoot], 0u);
}

}  // namespace
}  // namespace magstride
