// Zero-velocity detectors and stance segmentation on labelled segments: the
// simulator's truth stance labels, and synthetic still and moving signals.
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/nav/stance_segmenter.h"
#include "common/nav/zero_velocity_detector.h"
#include "host/recording/recording.h"
#include "tests/support/simulate.h"
#include "tools/eval/evaluation.h"

namespace magstride {
namespace {

using magstride::testing::simulate;

TEST(ZeroVelocityDetector, StillSignalIsStillAndMotionIsNot) {
  for (auto kind : {DetectorKind::kShoe, DetectorKind::kAred, DetectorKind::kAmvd}) {
    DetectorConfig<float> cfg;
    cfg.kind = kind;
    cfg.window = 5;
    cfg.gravity_mps2 = 9.81f;
    cfg.threshold = kind == DetectorKind::kShoe ? 3e4f : 0.05f;
    ZeroVelocityDetector<float> det(cfg);
    ImuSample<float> s;
    s.accel_b_mps2 = Eigen::Vector3f(0.3f, -0.2f, 9.80f);  // tilted, still
    bool still = false;
    for (int k = 0; k < 10; ++k) still = det.push(s);
    EXPECT_TRUE(still) << int(kind);
    s.gyro_b_radps = Eigen::Vector3f(0, 2.0f, 0);  // swing-like pitch rate
    s.accel_b_mps2 = Eigen::Vector3f(5.0f, 0, 12.0f);
    for (int k = 0; k < 10; ++k) {
      ImuSample<float> m = s;
      m.accel_b_mps2.x() += float(k % 3);  // varying, as in a swing
      still = det.push(m);
    }
    EXPECT_FALSE(still) << int(kind);
  }
}

TEST(ZeroVelocityDetector, NotStillUntilWindowIsFull) {
  DetectorConfig<double> cfg;
  cfg.window = 8;
  ZeroVelocityDetector<double> det(cfg);
  ImuSample<double> s;
  s.accel_b_mps2 = Eigen::Vector3d(0, 0, cfg.gravity_mps2);
  for (int k = 0; k < 7; ++k) EXPECT_FALSE(det.push(s));
  EXPECT_TRUE(det.push(s));
}

TEST(StanceSegmenter, MinimumDurationAndEvents) {
  StanceSegmenter seg(StanceSegmenterConfig{40000});
  int64_t t = 0;
  // A 20 ms still blip is not a stance.
  for (int k = 0; k < 8; ++k, t += 2500) EXPECT_EQ(seg.update(true, t), StanceEvent::kNone);
  EXPECT_EQ(seg.update(false, t), StanceEvent::kNone);
  t += 2500;
  StanceEvent ev = StanceEvent::kNone;
  int starts = 0;
  for (int k = 0; k < 40; ++k, t += 2500) {
    ev = seg.update(true, t);
    starts += ev == StanceEvent::kStanceStart;
  }
  EXPECT_EQ(starts, 1);
  EXPECT_TRUE(seg.in_stance());
  EXPECT_EQ(seg.update(false, t), StanceEvent::kStanceEnd);
  EXPECT_FALSE(seg.in_stance());
}

// Precision and recall of each detector against the simulator's stance truth
// on realistic (noisy) sensors. Recall is below 1 by design: the trailing
// window and the minimum duration declare stance late.
TEST(ZeroVelocityDetector, MatchesSimulatedStanceLabels) {
  const std::string path = simulate("straight59", 4242);
  rec::Recording r;
  std::string err;
  ASSERT_TRUE(rec::load_recording(path, r, err)) << err;
  for (auto kind : {DetectorKind::kShoe, DetectorKind::kAred, DetectorKind::kAmvd}) {
    eval::EvalOptions opt;
    opt.detector = kind;
    eval::EvalResult res;
    ASSERT_TRUE(eval::evaluate(r, opt, res, err)) << err;
    for (const char* foot : {"left", "right"}) {
      const auto& f = res.metrics["feet"][foot];
      // The truth is "not moving at all"; a detector also calls still the
      // slow start of the heel rise in terminal stance (the simulator's
      // forefoot rocker, docs/simulator.md), which is what real feet do to
      // ZUPTs. Measured 0.92-0.95 with it (above 0.97 without).
      EXPECT_GT(f["stance_precision"].get<double>(), 0.88) << int(kind) << " " << foot;
      EXPECT_GT(f["stance_recall"].get<double>(), 0.75) << int(kind) << " " << foot;
    }
  }
}

}  // namespace
}  // namespace magstride

namespace magstride {
namespace {

// A synthetic gait at 200 Hz: per stride (1 s), a swing at swing_radps and a
// stance of 0.3 s rolling at stance_radps (a V: fastest at its ends).
struct GaitResult {
  int still_samples_late = 0;  // still samples in the last 3 strides
  double last_threshold = 0;
};
GaitResult run_gait(ZeroVelocityDetector<double>& det, int strides, double stance_radps, int64_t& t_us) {
  GaitResult r;
  for (int s = 0; s < strides; ++s) {
    for (int k = 0; k < 200; ++k, t_us += 5000) {
      ImuSample<double> m;
      m.time_us = t_us;
      double rate;
      if (k < 60) {
        const double x = std::abs(k - 30) / 30.0;  // 0 at mid-stance
        rate = stance_radps * (0.3 + 0.7 * x) + (x > 0.8 ? 6.0 * (x - 0.8) : 0.0);
      } else {
        rate = 8.0 * std::sin(M_PI * (k - 60) / 140.0) + 0.5;
      }
      m.gyro_b_radps = Eigen::Vector3d(0.1 * rate, rate, 0.05 * rate);
      m.accel_b_mps2 = Eigen::Vector3d(0, 0, 9.81) + (k < 60 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(6, 0, 3));
      const bool still = det.push(m);
      if (s >= strides - 3 && still) ++r.still_samples_late;
    }
  }
  r.last_threshold = det.threshold();
  return r;
}

TEST(ZeroVelocityDetector, AdaptiveThresholdFollowsAFastGaitAndComesBack) {
  DetectorConfig<double> cfg;
  cfg.gravity_mps2 = 9.81;
  cfg.window = 3;
  ZeroVelocityDetector<double> fixed(cfg);
  cfg.adaptive = true;
  ZeroVelocityDetector<double> adaptive(cfg);
  int64_t t_fixed = 0, t_adaptive = 0;
  // Fast gait: a stance that never rotates slower than 2.0 * 0.3 = 0.6 rad/s
  // (statistic 1.2e7 at mid-stance: above the fixed 1e7 throughout; measured
  // 0 still samples fixed, 174 of the 180 stance samples adaptive).
  const GaitResult f = run_gait(fixed, 8, 2.0, t_fixed);
  const GaitResult a = run_gait(adaptive, 8, 2.0, t_adaptive);
  EXPECT_EQ(f.last_threshold, cfg.threshold);
  EXPECT_GT(a.last_threshold, 3.0 * cfg.threshold);
  EXPECT_LE(a.last_threshold, cfg.adapt_max_threshold);
  EXPECT_GT(a.still_samples_late, f.still_samples_late + 15) << "fixed " << f.still_samples_late;
  // A planted stance (0.018 rad/s at mid-stance) puts the threshold back
  // at the base within a block.
  const GaitResult calm = run_gait(adaptive, 3, 0.06, t_adaptive);
  EXPECT_EQ(calm.last_threshold, cfg.threshold);
  // Swings are never still, adaptive or not.
  ImuSample<double> swing;
  swing.time_us = t_adaptive + 5000;
  swing.gyro_b_radps = Eigen::Vector3d(0, 5.0, 0);
  swing.accel_b_mps2 = Eigen::Vector3d(6, 0, 12);
  for (int k = 0; k < 3; ++k) swing.time_us += 5000, adaptive.push(swing);
  EXPECT_FALSE(adaptive.push(swing));
}


// The adaptive detector at 200 Hz with a 15 ms window, as the tests below
// build it.
DetectorConfig<double> adaptive_200hz_config() {
  DetectorConfig<double> c;
  c.gravity_mps2 = 9.81;
  c.window = 3;
  c.adaptive = true;
  return c;
}

// The motion-following split (DetectorConfig::split).
DetectorConfig<double> split_config(bool split) {
  DetectorConfig<double> c = adaptive_200hz_config();
  c.split = split;
  return c;
}
// A slow motion (a leg lift, a crawl): per 2 s stride, a 0.6 s stance that
// turns at 0.02 rad/s (statistic ~1e4), then a 1.4 s swing that never turns
// faster than 0.45 rad/s (statistic 3e5-7e6: below the base 1e7
// throughout). Counts the still samples of the last 3 strides' swings.
struct SlowResult {
  int still_in_swing = 0, still_in_stance = 0;
  double last_threshold = 0;
};
SlowResult run_slow_motion(ZeroVelocityDetector<double>& det, int strides, int64_t& t_us) {
  SlowResult r;
  for (int s = 0; s < strides; ++s) {
    for (int k = 0; k < 400; ++k, t_us += 5000) {
      ImuSample<double> m;
      m.time_us = t_us;
      const bool stance = k < 120;
      const double rate = stance ? 0.02 : 0.1 + 0.35 * std::sin(M_PI * (k - 120) / 280.0);
      m.gyro_b_radps = Eigen::Vector3d(0.2 * rate, rate, 0.1 * rate);
      m.accel_b_mps2 = Eigen::Vector3d(0, 0, 9.81) + (stance ? Eigen::Vector3d::Zero() : Eigen::Vector3d(0.4, 0, 0.2));
      const bool still = det.push(m);
      // The centred window's edges belong to neither phase.
      if (s >= strides - 3 && still && k >= 125 && k < 395) ++r.still_in_swing;
      if (s >= strides - 3 && still && k >= 5 && k < 115) ++r.still_in_stance;
    }
  }
  r.last_threshold = det.threshold();
  return r;
}

TEST(ZeroVelocityDetector, SplitLowersTheThresholdUnderASlowSwing) {
  ZeroVelocityDetector<double> gait_only(split_config(false)), split(split_config(true));
  int64_t t0 = 0, t1 = 0;
  const SlowResult g = run_slow_motion(gait_only, 8, t0);
  const SlowResult s = run_slow_motion(split, 8, t1);
  // Without the split the whole slow swing is "still" (3 x 270 samples).
  EXPECT_GT(g.still_in_swing, 700);
  EXPECT_EQ(g.last_threshold, 1e7);
  // With it the threshold sits under the swing and the stances stay.
  EXPECT_LT(s.last_threshold, 1e6);
  EXPECT_GE(s.last_threshold, split_config(true).split_min_threshold);
  EXPECT_LT(s.still_in_swing, 60);
  EXPECT_EQ(s.still_in_stance, 3 * 110);
}

TEST(ZeroVelocityDetector, SplitLeavesWalkingAndTheFastGaitsRaise) {
  // Level walking (run_gait's planted stance, 8 rad/s swings): the moving
  // mode is high, the split is capped at the base threshold.
  ZeroVelocityDetector<double> det(split_config(true));
  int64_t t = 0;
  const GaitResult calm = run_gait(det, 6, 0.06, t);
  EXPECT_EQ(calm.last_threshold, 1e7);
  // A fast gait's raise stands: its cap is 0.75 decades under the swing.
  ZeroVelocityDetector<double> plain(split_config(false));
  ZeroVelocityDetector<double> split(split_config(true));
  int64_t tp = 0, ts = 0;
  const GaitResult fp = run_gait(plain, 8, 2.0, tp);
  const GaitResult fs = run_gait(split, 8, 2.0, ts);
  EXPECT_GT(fs.last_threshold, 3e7);
  EXPECT_EQ(fs.last_threshold, fp.last_threshold);
  EXPECT_EQ(fs.still_samples_late, fp.still_samples_late);
}

TEST(ZeroVelocityDetector, SplitSaysNothingAboutAStandingFoot) {
  // Standing: one mode (sensor noise), so the base threshold, whatever the
  // noise's spread.
  ZeroVelocityDetector<double> det(split_config(true));
  ImuSample<double> m;
  uint32_t lcg = 12345;
  for (int k = 0; k < 200 * 20; ++k) {
    m.time_us = 5000 * int64_t(k);
    lcg = lcg * 1664525u + 1013904223u;
    const double n = double(lcg >> 8) / double(1 << 24) - 0.5;  // uniform +/-0.5
    m.gyro_b_radps = Eigen::Vector3d(0.004 * n, -0.003 * n, 0.002);
    m.accel_b_mps2 = Eigen::Vector3d(0.01 * n, 0, 9.81);
    EXPECT_TRUE(det.push(m) || k < 3) << k;
  }
  EXPECT_EQ(det.threshold(), 1e7);
}

TEST(ZeroVelocityDetector, SplitTakesAStandingFootsSpreadForNoMotion) {
  // Standing that sways: 0.5 s quiet (0.002 rad/s, statistic ~1e2), 0.5 s
  // swaying (0.05 rad/s, ~8e4), two modes 2.8 decades apart. Their "moving"
  // mode would set a threshold of 10^3.7, under split_min: it is the
  // standing foot's own spread, and no split. The first stance of a fast
  // walk after it (0.35 rad/s, statistic 4e6) is still at the base
  // threshold; a split clamped at split_min (1e5) would miss it
  // (PyShoe 2017-11-27-11-18-11 lost its first two stances so).
  ZeroVelocityDetector<double> det(split_config(true));
  ImuSample<double> m;
  m.accel_b_mps2 = Eigen::Vector3d(0, 0, 9.81);
  int64_t t = 0;
  for (int k = 0; k < 200 * 10; ++k, t += 5000) {
    m.time_us = t;
    const double rate = (k / 100) % 2 ? 0.05 : 0.002;
    m.gyro_b_radps = Eigen::Vector3d(0, rate, 0);
    EXPECT_TRUE(det.push(m) || k < 3) << k;
  }
  EXPECT_EQ(det.threshold(), 1e7);
  m.gyro_b_radps = Eigen::Vector3d(0, 0.35, 0);
  int still = 0;
  for (int k = 0; k < 20; ++k, t += 5000) {
    m.time_us = t;
    still += det.push(m);
  }
  EXPECT_EQ(still, 20);
}

// The fast-gait window (DetectorConfig::fast_window). A rolling foot's rate
// wobbles within its short stance (here at 33 Hz, +/-70 %): over the 15 ms
// window the statistic crosses the raised threshold within the stance, and the
// 40 ms minimum stance keeps only its last run; over 30 ms, centred on the
// same sample, the stance is one valley (measured: 21 against 54 stance
// samples in 3 strides). In calm gait the threshold stays at the base and the
// short window decides, sample for sample as without a fast window (later by
// the longer centring's one sample).
struct Phases {
  int stances = 0, still = 0;
};
// Sample j of a 0.75 s stride at 200 Hz: a 0.15 s stance whose rate has its
// minimum stance_radps at mid-stance and wobbles, then the swing.
ImuSample<double> wobbly_gait_sample(int j, double stance_radps, int64_t t_us) {
  ImuSample<double> m;
  m.time_us = t_us;
  double rate;
  if (j < 30) {
    const double x = std::abs(j - 15) / 15.0;
    rate = stance_radps * (1.0 + 2.0 * x * x) * (1.0 + 0.7 * std::sin(M_PI * j / 3.0 + 0.7));
  } else {
    rate = 8.0 * std::sin(M_PI * (j - 30) / 120.0) + 2.0;
  }
  m.gyro_b_radps = Eigen::Vector3d(0.1 * rate, rate, 0.05 * rate);
  m.accel_b_mps2 = Eigen::Vector3d(0, 0, 9.81) + (j < 30 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(6, 0, 3));
  return m;
}
Phases run_wobbly_gait(ZeroVelocityDetector<double>& det, int strides, double stance_radps, int64_t& t_us) {
  Phases p;
  StanceSegmenter seg(StanceSegmenterConfig{40000});
  for (int s = 0; s < strides; ++s) {
    for (int j = 0; j < 150; ++j, t_us += 5000) {
      const bool still = det.push(wobbly_gait_sample(j, stance_radps, t_us));
      const bool late = s >= strides - 3;
      if (seg.update(still, t_us) == StanceEvent::kStanceStart && late) ++p.stances;
      if (late && seg.in_stance()) ++p.still;
    }
  }
  return p;
}
// The adaptive detector at 200 Hz with a 15 ms window, without and with a
// 30 ms fast-gait window.
struct DetectorPair {
  DetectorConfig<double> cfg;
  ZeroVelocityDetector<double> short_only, with_fast;
  static DetectorConfig<double> config(int fast_window) {
    DetectorConfig<double> c = adaptive_200hz_config();
    c.fast_window = fast_window;
    return c;
  }
  DetectorPair() : cfg(config(6)), short_only(config(0)), with_fast(config(6)) {}
};

TEST(ZeroVelocityDetector, FastWindowMakesAWobblingFastStanceOneStance) {
  DetectorPair d;
  EXPECT_EQ(d.short_only.span(), 3);
  EXPECT_EQ(d.with_fast.span(), 6);
  int64_t t0 = 0, t1 = 0;
  const Phases a = run_wobbly_gait(d.short_only, 8, 0.3, t0);
  const Phases b = run_wobbly_gait(d.with_fast, 8, 0.3, t1);
  EXPECT_GT(d.with_fast.threshold(), 2.0 * d.cfg.threshold);
  EXPECT_EQ(b.stances, 3) << "short window alone: " << a.stances;
  EXPECT_GT(b.still, a.still + 20) << "short window alone: " << a.still;
  // With the threshold raised, the decision is the 30 ms statistic itself
  // (the same as a plain 6-sample detector's on the same samples), not the
  // short one against a threshold learnt from the long one (that mix, on the
  // PyShoe Vicon set: worst trial 0.45 m against 0.34).
  DetectorConfig<double> plain_long = DetectorPair::config(0);
  plain_long.window = 6;
  plain_long.adaptive = false;
  ZeroVelocityDetector<double> ref(plain_long);
  int compared = 0;
  for (int j = 0; j < 300; ++j, t1 += 5000) {
    const ImuSample<double> m = wobbly_gait_sample(j % 150, 0.3, t1);
    const bool still = d.with_fast.push(m);
    ref.push(m);
    if (j < 6) continue;
    ASSERT_GT(d.with_fast.threshold(), d.cfg.threshold) << j;
    EXPECT_DOUBLE_EQ(d.with_fast.statistic(), ref.statistic()) << j;
    EXPECT_EQ(still, ref.statistic() < d.with_fast.threshold()) << j;
    ++compared;
  }
  EXPECT_EQ(compared, 294);
}

TEST(ZeroVelocityDetector, FastWindowLeavesCalmGaitToTheShortWindow) {
  DetectorPair d;
  // Calm, wobbly stances: 0.03 rad/s at mid-stance.
  std::vector<bool> a, b;
  int64_t t = 0;
  for (int k = 0; k < 1500; ++k, t += 5000) {
    const ImuSample<double> m = wobbly_gait_sample(k % 150, 0.03, t);
    a.push_back(d.short_only.push(m));
    b.push_back(d.with_fast.push(m));
    EXPECT_EQ(d.with_fast.threshold(), d.cfg.threshold) << k;
  }
  // The same centre sample: (6 - 1) / 2 - (3 - 1) / 2 = 1 sample later
  // (from the first full 6-sample span on).
  int still = 0;
  for (size_t k = 6; k < a.size(); ++k) {
    EXPECT_EQ(b[k], a[k - 1]) << k;
    still += a[k - 1];
  }
  EXPECT_GT(still, 200);
}

TEST(ZeroVelocityDetector, TrailingWindowsBothEndAtTheNewestSample) {
  // Trailing (FootNavigator::detector_centered false: no delay), the short
  // window must end at the newest sample with a fast window too: a foot that
  // starts to move is not still from its first moving sample on.
  DetectorConfig<double> c = DetectorPair::config(0);
  c.window = 5;
  c.centred = false;
  ZeroVelocityDetector<double> plain(c);
  c.fast_window = 12;
  ZeroVelocityDetector<double> with_fast(c);
  EXPECT_EQ(with_fast.span(), 12);
  ImuSample<double> m;
  m.accel_b_mps2 = Eigen::Vector3d(0, 0, 9.81);
  for (int k = 0; k < 40; ++k) {
    m.time_us = 5000 * k;
    if (k == 20) m.gyro_b_radps = Eigen::Vector3d(0, 3.0, 0);
    const bool p = plain.push(m), f = with_fast.push(m);
    if (k >= 12) {
      EXPECT_EQ(f, p) << k;
    }
    if (k >= 20) {
      EXPECT_FALSE(f) << k;
    }
  }
  // Not adaptive: the fast window is not used and adds no span.
  DetectorConfig<double> fixed = DetectorPair::config(6);
  fixed.adaptive = false;
  EXPECT_EQ(ZeroVelocityDetector<double>(fixed).span(), 3);
}

}  // namespace
}  // namespace magstride
