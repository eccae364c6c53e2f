// Zero-velocity detectors and stance segmentation on labelled segments: the
// simulator's truth stance labels, and synthetic still and moving signals.
#include <cmath>
#include <cstdlib>
#include <string>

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

}  // namespace
}  // namespace magstride
