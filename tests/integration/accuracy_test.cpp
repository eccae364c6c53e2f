// End to end: simulate realistic walks, run the navigation, and hold the
// accuracy to thresholds that catch a regression. Seeds are fixed but were
// drawn at random; the thresholds sit above what 20 other seeds showed
// (see the README's accuracy section), not at one seed's value.
#include <algorithm>
#include <cstdlib>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "host/recording/recording.h"
#include "tests/support/simulate.h"
#include "tests/support/test_seeds.h"
#include "tools/eval/evaluation.h"

namespace magstride {
namespace {

nlohmann::json run(const std::string& scenario, int seed, const eval::EvalOptions& opt = {}) {
  const std::string out = testing::simulate(scenario, seed);
  rec::Recording r;
  std::string err;
  EXPECT_TRUE(rec::load_recording(out, r, err)) << err;
  eval::EvalResult res;
  EXPECT_TRUE(eval::evaluate(r, opt, res, err)) << err;
  return res.metrics;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

TEST(Accuracy, Straight59ClassicalWithinHalfAPercent) {
  std::vector<double> h_pct, v_mean;
  for (int seed : {9001, 1729, 6174, 4104, 8128}) {
    const auto m = run("straight59", seed);
    EXPECT_NEAR(m["distance_m"].get<double>(), 59.0, 0.5);
    h_pct.push_back(m["horizontal_end_error_pct"].get<double>());
    v_mean.push_back(m["vertical_mean_abs_error_m"].get<double>());
    EXPECT_LT(h_pct.back(), 1.0) << "seed " << seed;  // no single run past 1 %
  }
  EXPECT_LT(median(h_pct), 0.5);   // 0.5 % of distance
  EXPECT_LT(median(v_mean), 0.30);
}

TEST(Accuracy, FloatCostsNothingAgainstTheDoubleOracle) {
  eval::EvalOptions dbl;
  dbl.use_double = true;
  const auto f = run("straight59", 3141);
  const auto d = run("straight59", 3141, dbl);
  EXPECT_NEAR(f["horizontal_end_error_m"].get<double>(), d["horizontal_end_error_m"].get<double>(), 0.02);
  EXPECT_NEAR(f["vertical_end_error_m"].get<double>(), d["vertical_end_error_m"].get<double>(), 0.02);
}

TEST(Accuracy, MixedRouteClosesWithinOnePercent) {
  const auto m = run("mixed500", 2718);
  EXPECT_GT(m["distance_m"].get<double>(), 500.0);
  ASSERT_TRUE(m["loop_closure_error_pct"].is_number());
  EXPECT_LT(m["loop_closure_error_pct"].get<double>(), 1.0);
  // Height drifts as on the real OpenShoe loops (0.7-0.8 m per 100 m since
  // the simulator's terminal-stance heel rise, docs/simulator.md): measured
  // 2.6 m mean over the 511 m.
  EXPECT_LT(m["vertical_mean_abs_error_m"].get<double>(), 4.0);
}

}  // namespace
}  // namespace magstride

namespace magstride {
namespace {

// The magnet correction measures the relative pose of the feet: with it, the
// estimated left-minus-right vector must be far closer to the truth than the
// two independent classical tracks give. 20 seeds of straight59, mean over the
// walk: classical 0.09-0.42 m (median 0.23), patent 0.02-0.14 (0.022 with
// step 4), fused 0.008-0.019 (0.012), chain 0.010-0.018 (0.015). Per seed,
// fused and chain are held against classical; patent, which can lose the
// lock for part of a walk, against an absolute bound.
TEST(MagnetCorrection, RelativePoseOfTheFeetIsHeld) {
  const CorrectionMode modes[] = {CorrectionMode::kClassical, CorrectionMode::kPatent, CorrectionMode::kFused,
                                  CorrectionMode::kChain};
  std::vector<double> rel[4];
  for (int seed : {5557, 7919}) {
    for (int k = 0; k < 4; ++k) {
      eval::EvalOptions opt;
      opt.mode = modes[k];
      const auto m = run("straight59", seed, opt);
      ASSERT_TRUE(m["relative_end_error_m"].is_number());
      rel[k].push_back(m["relative_mean_error_m"].get<double>());
      if (k > 0) {
        EXPECT_GT(m["fits"]["applied"].get<int>(), 20) << seed;
      }
      if (modes[k] == CorrectionMode::kChain) {
        EXPECT_GT(m["fits"]["step4_applied"].get<int>(), 20) << seed;  // the chain fits both steps
      }
    }
  }
  for (size_t i = 0; i < rel[0].size(); ++i) {
    EXPECT_LT(rel[2][i], 0.5 * rel[0][i]);
    EXPECT_LT(rel[2][i], 0.03);
    EXPECT_LT(rel[3][i], 0.5 * rel[0][i]);
    EXPECT_LT(rel[3][i], 0.03);
    EXPECT_LT(rel[1][i], 0.15);
  }
}

// METHOD.md steps 3-4 as a chain: each swing is fitted against the standing
// foot, so on ideal sensors (no noise, bias, soft iron or anomalies, where
// only the magnet's field is in question) the body's end error is the fits'
// rather than the integration's. Measured on seeds 8675, 309, 11, 12 (with
// the simulator's heel rise, which costs even ideal sensors height every
// stride): patent with step 4 0.015-0.022 m and chain 0.015-0.026 m against
// classical 0.301-0.314 m; mean height 0.086-0.094 m against 0.286-0.294 m.
// (With the rigid track model patent's step 4 reached 0.008-0.019 m here,
// but 0.158 m of height on one of these seeds: on ideal sensors a tilt the
// fit finds is the track's; on real ones mostly the accelerometer bias's.)
TEST(MagnetCorrection, Step4ChainsTheFitsOnIdealSensors) {
  for (int seed : {8675, 309}) {
    // Without the mid-stance roll. With it the ideal chain measures 0.077
    // and 0.083 m here (seeds 8675, 309; classical 0.146, 0.178) and its
    // mean height 0.21-0.23 m against classical's 0.01-0.02 (open,
    // docs/relpose-fit.md); before step 3's ambient turned with the sensor
    // it was 0.53 m. This test is about the chain on a still stance.
    const std::string out = testing::simulate("straight59", seed, "--ideal --anomaly-uT 0 0 --stance-roll-rad 0");
    rec::Recording r;
    std::string err;
    ASSERT_TRUE(rec::load_recording(out, r, err)) << err;
    // The floor-level prior off in all three: it holds classical's height to
    // millimetres here and the comparison is of the fits against the
    // integration (with it: classical 0.0037 m, steps 3-4 0.0024 m on 309).
    eval::EvalOptions classical, patent4, chain;
    classical.params = {{"floor_step", 0.0}};
    patent4.mode = CorrectionMode::kPatent;
    patent4.params = {{"step4", 1.0}, {"floor_step", 0.0}};
    chain.mode = CorrectionMode::kChain;
    chain.params = {{"floor_step", 0.0}};
    eval::EvalResult rc;
    ASSERT_TRUE(eval::evaluate(r, classical, rc, err)) << err;
    const double ec = rc.metrics["horizontal_end_error_m"].get<double>();
    const double hc = rc.metrics["vertical_mean_abs_error_m"].get<double>();
    for (const auto* opt : {&patent4, &chain}) {
      eval::EvalResult rp;
      ASSERT_TRUE(eval::evaluate(r, *opt, rp, err)) << err;
      EXPECT_GT(rp.fits.swing_applied, 30u) << seed;
      const double ep = rp.metrics["horizontal_end_error_m"].get<double>();
      const double hp = rp.metrics["vertical_mean_abs_error_m"].get<double>();
      EXPECT_LT(ep, 0.5 * ec) << "seed " << seed << ": classical " << ec << " m, steps 3-4 " << ep << " m";
      EXPECT_LT(ep, 0.03) << seed;
      EXPECT_LT(hp, 0.5 * hc) << "seed " << seed << ": classical " << hc << " m, steps 3-4 " << hp << " m";
    }
  }
}

// The like-for-like start (`--set donning_from_truth=1`): classical is
// scored with each foot's own truth heading, so the corrected modes may take
// the feet's relative pose at the start from the truth instead of the
// donning guess. The first fit then finds only what the first swing and its
// own error did (measured on seeds 1-4: 3-14 mrad of yaw, against 14-40
// mrad from the guess, the IMUs' mounting in the boots); without truth it is
// refused. (straight59, 20 seeds: chain body 0.228 m, classical 0.375.)
// Seeds (tests/support/test_seeds.h): one ordinary, and the two that failed
// the bounds of 0.03 once (824, 1174: below), held to today's.
class DonningFromTruth : public ::testing::TestWithParam<uint64_t> {};
INSTANTIATE_TEST_SUITE_P(Seeds, DonningFromTruth, ::testing::ValuesIn(testing::test_seeds({1})), testing::seed_name);
MAGSTRIDE_KNOWN_SEEDS_SUITE(DonningFromTruthKnownSeeds, DonningFromTruth, 824, 1174);

void donning_from_truth_starts_the_feet_in_their_true_pose(int seed) {
  const std::string out = testing::simulate("straight59", seed);
  rec::Recording r;
  std::string err;
  ASSERT_TRUE(rec::load_recording(out, r, err)) << err;
  eval::EvalOptions opt;
  opt.mode = CorrectionMode::kChain;
  opt.params = {{"donning_from_truth", 1.0}};
  eval::EvalResult res;
  ASSERT_TRUE(eval::evaluate(r, opt, res, err)) << err;
  double first_yaw = -1;
  for (const auto& f : res.fit_log)
    if (f.kind == 0 && f.applied) {
      first_yaw = std::fabs(f.rot_c_rad.z());
      break;
    }
  // Bounds from seeds 1-1400 (MAGSTRIDE_TEST_SEEDS=N repeats one): the
  // first applied yaw median 6 mrad, 99th percentile 24, worst 42 (seed 824;
  // 1174: 35); the relative pose's mean error median 12 mm, 99th percentile
  // 22, worst 73 mm (seed 824, an outlier of the chain mode's fits, not of
  // the donning). 0.03 for both failed 2 of the 1400. The donning guess
  // instead: 21-71 mrad on seeds 5, 36, 94, 211.
  EXPECT_GE(first_yaw, 0.0) << "seed " << seed;
  EXPECT_LT(first_yaw, 0.05) << "seed " << seed;
  EXPECT_LT(res.metrics["relative_mean_error_m"].get<double>(), 0.08) << "seed " << seed;
  if (std::getenv("MAGSTRIDE_DONNING_PRINT"))
    std::printf("seed %d first_yaw %.5f relative_mean %.5f\n", seed, first_yaw, res.metrics["relative_mean_error_m"].get<double>());
  r.feet[0].has_truth_att = false;
  EXPECT_FALSE(eval::evaluate(r, opt, res, err));
  EXPECT_NE(err.find("donning_from_truth"), std::string::npos) << err;
}

TEST_P(DonningFromTruth, StartsTheFeetInTheirTruePose) {
  donning_from_truth_starts_the_feet_in_their_true_pose(static_cast<int>(GetParam()));
}
TEST_P(DonningFromTruthKnownSeeds, StartsTheFeetInTheirTruePose) {
  donning_from_truth_starts_the_feet_in_their_true_pose(static_cast<int>(GetParam()));
}

// The floor-level prior (FootNavConfig::floor_step_m): on a level walk the
// height holds (straight59 seed 3, classical: vertical mean error 0.153 m
// without, 0.015 m with; end 0.286 / 0.007 m), and a flight of stairs is no
// floor (detour_upstairs seed 3 climbs 2 m: its end height error -0.004 m
// without, -0.071 m with).
TEST(FloorPrior, HoldsALevelWalksHeightAndLetsStairsClimb) {
  auto vertical = [](const std::string& scenario, double floor_step_m, const char* key) {
    const std::string out = testing::simulate(scenario, 3);
    rec::Recording r;
    std::string err;
    EXPECT_TRUE(rec::load_recording(out, r, err)) << err;
    eval::EvalOptions opt;
    opt.params = {{"floor_step", floor_step_m}};
    eval::EvalResult res;
    EXPECT_TRUE(eval::evaluate(r, opt, res, err)) << err;
    return res.metrics[key].get<double>();
  };
  const double level_without = vertical("straight59", 0.0, "vertical_mean_abs_error_m");
  const double level_with = vertical("straight59", 0.08, "vertical_mean_abs_error_m");
  EXPECT_GT(level_without, 0.1);
  EXPECT_LT(level_with, 0.3 * level_without);
  EXPECT_LT(std::fabs(vertical("detour_upstairs", 0.08, "vertical_end_error_m")), 0.15);
}

// A magnetometer reading is up to one IMU period older than the row it comes
// with; the fit takes both feet's poses at the reading's own instant. On
// ideal sensors the step-3 fits then explain the readings to the finite
// magnet's error alone (measured: median rms 0.012 uT, against 0.112 uT with
// the instant ignored, since step 3's ambient turns with the sensor; with a
// constant ambient 0.029 against 0.112 on the heel rise, and 0.38 against
// 0.40 once the stance rolled: the sensor's turn under the Earth field hid
// the timing; before the simulator's heel rise 0.01 against 0.08).
TEST(MagnetCorrection, ReadingsAreFittedAtTheirOwnInstant) {
  const std::string out = testing::simulate("straight59", 2357, "--ideal --anomaly-uT 0 0");
  rec::Recording r;
  std::string err;
  ASSERT_TRUE(rec::load_recording(out, r, err)) << err;
  ASSERT_TRUE(r.feet[1].has_mag_time);
  eval::EvalOptions opt;
  opt.mode = CorrectionMode::kFused;
  auto median_rms = [&](const rec::Recording& rec) {
    eval::EvalResult res;
    EXPECT_TRUE(eval::evaluate(rec, opt, res, err)) << err;
    std::vector<double> rms;
    for (const auto& f : res.fit_log)
      if (f.kind == 0 && f.status == 0) rms.push_back(f.rms_uT);
    EXPECT_GT(rms.size(), 30u);
    return rms.empty() ? 1e9 : median(rms);
  };
  const double timed = median_rms(r);
  r.feet[1].has_mag_time = false;
  const double untimed = median_rms(r);
  std::printf("step-3 fits, median rms: timed %.3f uT, untimed %.3f uT\n", timed, untimed);
  EXPECT_LT(timed, 0.5 * untimed) << "timed " << timed << " uT, untimed " << untimed << " uT";
}

}  // namespace
}  // namespace magstride
