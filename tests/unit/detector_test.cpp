// Zero-velocity detectors and stance segmentation on labelled segments: the
// simulator's truth stance labels, and synthetic still and moving signals.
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
      EXPECT_GT(f["stance_precision"].get<double>(), 0.97) << int(kind) << " " << foot;
      EXPECT_GT(f["stance_recall"].get<double>(), 0.75) << int(kind) << " " << foot;
    }
  }
}

}  // namespace
}  // namespace magstride
