// Simulator self-consistency: noise-free sensors integrated by the navigation
// reproduce the truth, and the truth itself is physically sane.
#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "host/recording/recording.h"
#include "tests/support/simulate.h"
#include "tools/eval/evaluation.h"
#include "common/nav/earth.h"
#include "common/nav/strapdown.h"
#include "tools/sim/gait.h"

namespace magstride {
namespace {

// The truth-integrating strapdown for a recording: its sidecar's gravity
// and Earth rate at its latitude.
StrapdownConfig<double> sidecar_strapdown_config(const rec::Recording& r) {
  StrapdownConfig<double> sc;
  sc.gravity_mps2 = r.sidecar["gravity_mps2"].get<double>();
  sc.earth_rate_n_radps = EarthModel::earth_rate_n_radps(r.sidecar["latitude_deg"].get<double>() * M_PI / 180.0);
  return sc;
}

using magstride::testing::simulate;

class IdealStraight59 : public ::testing::TestWithParam<int> {};

TEST_P(IdealStraight59, TrackMatchesTruthWithinOneCentimetre) {
  rec::Recording r;
  std::string err;
  // Without the mid-stance roll: this checks the integration where the foot
  // is truly still, and a rolling foot is never still (the roll's own
  // integration is checked below, StanceRollIntegratesBackToTheTruth).
  ASSERT_TRUE(rec::load_recording(simulate("straight59", GetParam(), "--ideal --stance-roll-rad 0"), r, err)) << err;
  // Noise-free sensors need no noise margin in the detector: a threshold of
  // 1e3 means a rate below ~5 mrad/s. The default (1e7, ~0.55 rad/s, sized for
  // real feet) fires during the slow start of heel-off and the end of
  // foot-flat, which on these ideal walks costs 4 cm horizontally and 9 cm in
  // height: detector error, not integration error, which is what this checks.
  eval::EvalOptions opt;
  opt.threshold = 1e3;
  eval::EvalResult res;
  ASSERT_TRUE(eval::evaluate(r, opt, res, err)) << err;
  for (const char* foot : {"left", "right"}) {
    const auto& f = res.metrics["feet"][foot];
    EXPECT_NEAR(f["distance_m"].get<double>(), 59.0, 0.3);
    EXPECT_LT(f["horizontal_max_error_m"].get<double>(), 0.01) << foot;
    EXPECT_LT(f["vertical_max_abs_error_m"].get<double>(), 0.01) << foot;
  }
}
// Seeds drawn once at random (not picked): gait variation and heading differ.
INSTANTIATE_TEST_SUITE_P(Seeds, IdealStraight59, ::testing::Values(31337, 8086, 271828));

TEST(Simulator, GaitIsPlausibleAndMixedRouteCloses) {
  const std::string path = simulate("mixed500", 77, "");
  rec::Recording r;
  std::string err;
  ASSERT_TRUE(rec::load_recording(path, r, err)) << err;
  ASSERT_TRUE(r.two_feet);
  ASSERT_TRUE(r.has_sidecar);
  EXPECT_TRUE(r.sidecar["ground_truth"]["loop"].get<bool>());
  EXPECT_GT(r.sidecar["route_length_m"].get<double>(), 500.0);
  for (int f = 0; f < 2; ++f) {
    const auto& fd = r.feet[f];
    size_t still = 0;
    double peak_gyro = 0, peak_acc = 0, z_max = -1e9;
    for (size_t k = 0; k < r.rows; ++k) {
      still += fd.gt_stance[k];
      peak_gyro = std::max(peak_gyro, fd.gyro_radps[k].norm());
      peak_acc = std::max(peak_acc, fd.accel_mps2[k].norm());
      z_max = std::max(z_max, fd.gt_pos_m[k].z());
    }
    const double still_frac = double(still) / double(r.rows);
    // Includes the stops and the rests' slow roll; the heel rise of terminal
    // stance is motion (0.33 measured; OpenShoe's loops: 0.34 of the samples
    // detected still).
    EXPECT_GT(still_frac, 0.28);
    EXPECT_LT(still_frac, 0.70);
    // The rests roll (docs/simulator.md): the truth turns slowly (0.01-0.5
    // rad/s) in a good part of the walk. From the truth attitude, not the
    // noisy gyro.
    size_t slow = 0;
    for (size_t k = 1; k < r.rows; ++k) {
      const double dt = double(r.time_us[k] - r.time_us[k - 1]) * 1e-6;
      const double w = Eigen::AngleAxisd(fd.gt_q_world_from_body[k - 1].conjugate() * fd.gt_q_world_from_body[k]).angle() / dt;
      slow += w > 0.01 && w < 0.5;
    }
    EXPECT_GT(double(slow) / double(r.rows), 0.15) << "foot " << f;
    EXPECT_GT(peak_gyro, 5.0);     // swing pitch rates of real gait: 6-12 rad/s
    EXPECT_LT(peak_gyro, 20.0);
    EXPECT_GT(peak_acc, 3 * 9.8);  // heel strike
    EXPECT_GT(z_max, 12 * 0.17);   // the stairs were climbed
    EXPECT_LT((fd.gt_pos_m.back() - fd.gt_pos_m.front()).norm(), 0.05);
  }
  // The magnetometer runs at its own ODR: rows without a sample are NaN.
  size_t mag = 0;
  for (const auto& m : r.feet[1].mag_uT) mag += m.allFinite();
  EXPECT_NEAR(double(mag) / double(r.rows), 155.0 / 400.0, 0.01);
}

// The mid-stance roll (tools/sim/gait.h) is C2 and its sensor readings are
// its derivatives: noise-free readings integrated from the walk's first still
// sample (a 4 s stand, then the walk: 8 s in all), with no ZUPT at all,
// follow the truth through landings, rolling rests, heel rises and swings.
// With --heel-rise-exit-factor 2 (the heel rise handing its rate on to the
// push-off, docs/simulator.md) the same: 7.5 and 17 mm.
TEST(Simulator, StanceRollIntegratesBackToTheTruth) {
  for (const char* extra : {"", " --heel-rise-exit-factor 2"}) {
    SCOPED_TRACE(extra);
    rec::Recording r;
    std::string err;
    ASSERT_TRUE(rec::load_recording(simulate("straight59", 4711, std::string("--ideal --anomaly-uT 0 0") + extra), r, err))
        << err;
    ASSERT_GT(r.sidecar["gait"]["stance_roll_rad"].get<double>(), 0.0);
    for (int f = 0; f < 2; ++f) {
      const auto& fd = r.feet[f];
      Strapdown<double> sd(sidecar_strapdown_config(r));
      NavState<double> st;
      st.pos_n_m = fd.gt_pos_m[0];
      st.vel_n_mps.setZero();
      st.q_nav_from_body = fd.gt_q_world_from_body[0];
      ASSERT_TRUE(fd.gt_stance[0]);
      double worst = 0.0, worst_att = 0.0;
      size_t rests_rolled = 0;
      const size_t n = std::min<size_t>(r.rows, size_t(8.0 / (double(r.time_us[1] - r.time_us[0]) * 1e-6)));
      for (size_t k = 1; k < n; ++k) {
        ImuSample<double> a, b;
        a.accel_b_mps2 = fd.accel_mps2[k - 1];
        a.gyro_b_radps = fd.gyro_radps[k - 1];
        b.accel_b_mps2 = fd.accel_mps2[k];
        b.gyro_b_radps = fd.gyro_radps[k];
        sd.propagate(st, a, b, double(r.time_us[k] - r.time_us[k - 1]) * 1e-6);
        worst = std::max(worst, (st.pos_n_m - fd.gt_pos_m[k]).norm());
        worst_att = std::max(worst_att, Eigen::AngleAxisd(st.q_nav_from_body.conjugate() * fd.gt_q_world_from_body[k]).angle());
        rests_rolled += fd.gt_stance[k] && fd.gyro_radps[k].norm() > 0.01;
      }
      EXPECT_GT(rests_rolled, 100u) << "foot " << f << ": no slow, rolling rest in the first 8 s";
      // Pure strapdown through 4 s of swings drifts by itself (the 400 Hz
      // scheme's error on 3-10 rad/s swings): worst 7 and 15 mm on this walk
      // (at 7.5 s the right foot is 12.4 mm off, 12.6 without the roll; the
      // attitude 3e-5 rad). The roll's first version, whose contact started at
      // mid-foot while the landing turned about the heel (a 1.7 cm/s velocity
      // step at every landing), gave 55-97 mm here.
      EXPECT_LT(worst, 0.025) << "foot " << f;
      EXPECT_LT(worst_att, 1e-3) << "foot " << f;
      std::printf("foot %d%s: worst position %.4f m, attitude %.2e rad over the first 8 s\n", f, extra, worst,
                  worst_att);
    }
  }
}

// The firefighter motions (docs/simulator.md, "Motions") are analytic and
// C2 too: on fireground's noise-free readings, pure strapdown (no ZUPT)
// restarted from the truth every 3 s follows the truth through every
// motion. The restart's velocity is the truth positions' five-point
// derivative (their 1 um rounding: ~1 mm over a window). Also what the
// motions must look like to a detector: the crawling boot inverted, the
// kneeling boot on its toe, no rung stance level, a run's flight phase.
TEST(Simulator, FiregroundMotionsIntegrateBackToTheTruth) {
  const std::string path = simulate("fireground", 2718, "--ideal --anomaly-uT 0 0");
  rec::Recording r;
  rec::CsvTable table;
  std::string err;
  ASSERT_TRUE(rec::load_recording(path, r, err)) << err;
  ASSERT_TRUE(rec::read_csv(path, table, err)) << err;
  const int motion_col = table.col("gt_motion");
  ASSERT_GE(motion_col, 0);
  ASSERT_EQ(r.sidecar["motion_codes"]["5"].get<std::string>(), "crawl");
  std::vector<int> code(r.rows);
  for (size_t k = 0; k < r.rows; ++k) code[k] = int(table.at(k, motion_col));
  const double dt = double(r.time_us[1] - r.time_us[0]) * 1e-6;
  const size_t window = size_t(3.0 / dt);
  std::array<double, sim::kMotionCodeCount> worst{};
  std::array<size_t, sim::kMotionCodeCount> rows{};
  for (int f = 0; f < 2; ++f) {
    const auto& fd = r.feet[f];
    Strapdown<double> sd(sidecar_strapdown_config(r));
    for (size_t k0 = 2; k0 + window + 2 < r.rows; k0 += window) {
      NavState<double> st;
      st.pos_n_m = fd.gt_pos_m[k0];
      st.vel_n_mps = (fd.gt_pos_m[k0 - 2] - 8.0 * fd.gt_pos_m[k0 - 1] + 8.0 * fd.gt_pos_m[k0 + 1] -
                      fd.gt_pos_m[k0 + 2]) / (12.0 * dt);
      st.q_nav_from_body = fd.gt_q_world_from_body[k0];
      for (size_t k = k0 + 1; k <= k0 + window; ++k) {
        ImuSample<double> a, b;
        a.accel_b_mps2 = fd.accel_mps2[k - 1];
        a.gyro_b_radps = fd.gyro_radps[k - 1];
        b.accel_b_mps2 = fd.accel_mps2[k];
        b.gyro_b_radps = fd.gyro_radps[k];
        sd.propagate(st, a, b, double(r.time_us[k] - r.time_us[k - 1]) * 1e-6);
        const size_t c = size_t(code[k]);
        ASSERT_LT(c, worst.size());
        worst[c] = std::max(worst[c], (st.pos_n_m - fd.gt_pos_m[k]).norm());
        ++rows[c];
      }
    }
  }
  for (int c = 0; c < sim::kMotionCodeCount; ++c) {
    EXPECT_GT(rows[size_t(c)], 0u) << sim::motion_name(c) << " missing from fireground";
    std::printf("%-12s worst position %.4f m (3 s windows of pure strapdown)\n", sim::motion_name(c), worst[size_t(c)]);
    EXPECT_LT(worst[size_t(c)], 0.03) << sim::motion_name(c);
  }

  // At rest (gt_stance): the body z axis's height in the world, per motion;
  // on the ladder, off its floors (fireground's upper floor 2.52 m up, the
  // ladder's top 3 m above it).
  std::array<std::vector<double>, sim::kMotionCodeCount> up_z;
  size_t run_rows = 0, run_flight = 0;
  const double z_rest = r.feet[0].gt_pos_m.front().z() + 2.52;
  for (size_t k = 0; k < r.rows; ++k) {
    for (int f = 0; f < 2; ++f) {
      const double z = r.feet[f].gt_pos_m[k].z();
      const bool on_rung = z > z_rest + 0.1 && z < z_rest + 2.9;
      if (r.feet[f].gt_stance[k] && (code[k] != sim::kMotionLadderUp || on_rung))
        up_z[size_t(code[k])].push_back((r.feet[f].gt_q_world_from_body[k] * Eigen::Vector3d::UnitZ()).z());
    }
    if (code[k] == sim::kMotionRun) {
      ++run_rows;
      run_flight += !r.feet[0].gt_stance[k] && !r.feet[1].gt_stance[k] &&
                    std::min(r.feet[0].gt_pos_m[k].z(), r.feet[1].gt_pos_m[k].z()) > z_rest + 0.01;
    }
  }
  ASSERT_GT(up_z[sim::kMotionLadderUp].size(), 1000u);
  // The crawl's toe drags through its "stances"; a run's stance rolls:
  // neither foot holds exactly still for long.
  size_t crawl_rest = 0, crawl_sliding = 0, run_longest_still = 0;
  for (int f = 0; f < 2; ++f) {
    size_t still_run = 0;
    for (size_t k = 1; k < r.rows; ++k) {
      const bool moved = (r.feet[f].gt_pos_m[k] - r.feet[f].gt_pos_m[k - 1]).norm() > 0.0 ||
                         r.feet[f].gyro_radps[k].norm() > 1e-4;  // above the Earth's rate
      const bool inverted = (r.feet[f].gt_q_world_from_body[k] * Eigen::Vector3d::UnitZ()).z() < 0.0;
      if (code[k] == sim::kMotionCrawl && r.feet[f].gt_stance[k] && inverted) {
        ++crawl_rest;
        crawl_sliding += moved;
      }
      still_run = code[k] == sim::kMotionRun && !moved ? still_run + 1 : 0;
      run_longest_still = std::max(run_longest_still, still_run);
    }
  }
  EXPECT_GT(double(crawl_sliding) / double(crawl_rest), 0.9);
  EXPECT_LT(double(run_longest_still) * dt, 0.05);
  auto share = [](const std::vector<double>& v, double lo, double hi) {
    return double(std::count_if(v.begin(), v.end(), [&](double z) { return z >= lo && z <= hi; })) / double(v.size());
  };
  EXPECT_GT(share(up_z[sim::kMotionCrawl], -1.0, -0.2), 0.8);  // inverted (or on its side a little)
  EXPECT_GT(share(up_z[sim::kMotionKneel], 0.0, 0.5), 0.3);    // one boot on its toe, the other flat
  EXPECT_LT(share(up_z[sim::kMotionLadderUp], 0.99999, 1.0), 0.05);  // no rung stance level
  EXPECT_GT(double(run_flight) / double(run_rows), 0.05);       // both feet off the ground
  std::printf("at rest, body z up: crawl in [-1, -0.2] %.2f, kneel in [0, 0.5] %.2f, ladder up level %.3f; "
              "run: both feet up %.2f; inverted crawl rests sliding %.2f; longest still in a run %.3f s\n",
              share(up_z[sim::kMotionCrawl], -1.0, -0.2), share(up_z[sim::kMotionKneel], 0.0, 0.5),
              share(up_z[sim::kMotionLadderUp], 0.99999, 1.0), double(run_flight) / double(run_rows),
              double(crawl_sliding) / double(crawl_rest), double(run_longest_still) * dt);
}

// The firefighter motions added a column (gt_motion, last) and nothing else:
// straight59 seed 7's other columns are byte for byte those of the
// simulator before them (FNV-1a 64 of that file, 6823855 bytes). It pins
// this toolchain's libm too; a deliberate change to the walk changes it.
TEST(Simulator, Straight59IsAsBeforeTheMotions) {
  std::ifstream in(simulate("straight59", 7, ""));
  std::string line;
  uint64_t h = 0xcbf29ce484222325ull;
  size_t bytes = 0;
  while (std::getline(in, line)) {
    const auto comma = line.rfind(',');
    ASSERT_NE(comma, std::string::npos);
    line.resize(comma);
    line += '\n';
    for (unsigned char c : line) h = (h ^ c) * 0x100000001b3ull;
    bytes += line.size();
  }
  EXPECT_EQ(bytes, 6823855u);
  EXPECT_EQ(h, 0xf0f39bda344177deull);
}

TEST(Simulator, SameSeedSameOutputDifferentSeedDifferent) {
  auto read = [](const std::string& p) {
    std::ifstream f(p);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  };
  const std::string a = read(simulate("straight59", 5, "--rate 100"));
  const std::string a_again = read(simulate("straight59", 5, "--rate 100"));
  const std::string b = read(simulate("straight59", 6, "--rate 100"));
  EXPECT_EQ(a, a_again);
  EXPECT_NE(a, b);
}

TEST(Simulator, BadArgumentsFailWithMessage) {
  const std::string sim = MAGSTRIDE_SIM_EXE;
  EXPECT_NE(std::system((sim + " --scenario nosuch -o /tmp/x.csv 2>/dev/null").c_str()), 0);
  EXPECT_NE(std::system((sim + " --scenario straight59 2>/dev/null").c_str()), 0);
  EXPECT_NE(std::system((sim + " --scenario straight59 --rate abc -o /tmp/x.csv 2>/dev/null").c_str()), 0);
  EXPECT_EQ(std::system((sim + " --help >/dev/null").c_str()), 0);
}

}  // namespace
}  // namespace magstride
