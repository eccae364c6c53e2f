// The clip repair on synthetic swing peaks: a clipped peak's lost rotation
// comes back, unclipped data passes bit for bit, what it cannot repair it
// passes on and counts; gyro and accelerometer channels follow one rule.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "common/nav/foot_navigator.h"
#include "common/nav/clip_repair.h"
#include "tests/support/test_seeds.h"

namespace magstride {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A swing's pitch-rate peak, negative as the GX5-25's y axis: -amp at its
// middle, a half sine of `width_s`, on a base of -2 rad/s.
template <typename T>
std::vector<ImuSample<T>> swing_peak(double amp, double width_s, double rate_hz, double jitter_s, uint32_t seed,
                                     std::vector<double>* truth_radps) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<ImuSample<T>> out;
  const int n = int(std::ceil((width_s + 0.2) * rate_hz));
  for (int k = 0; k < n; ++k) {
    const double t = k / rate_hz + (k > 0 ? jitter_s * u(rng) : 0.0);
    const double x = (t - 0.1) / width_s;
    const double w = -2.0 - (x > 0 && x < 1 ? (amp - 2.0) * std::sin(kPi * x) : 0.0);
    ImuSample<T> s;
    s.time_us = int64_t(std::llround(t * 1e6));
    s.accel_b_mps2 = Vec3<T>(T(1), T(2), T(-9.8));
    s.gyro_b_radps = Vec3<T>(T(0.3), T(w), T(0.1));
    out.push_back(s);
    if (truth_radps) truth_radps->push_back(w);
  }
  return out;
}

// Runs samples through the repair (flushed with copies of the last one) and
// returns what comes out for the inputs, in order.
template <typename T>
std::vector<ImuSample<T>> run(ClipRepair<T>& r, const std::vector<ImuSample<T>>& in) {
  std::vector<ImuSample<T>> out;
  ImuSample<T> s;
  for (const auto& x : in)
    if (r.push(x, s)) out.push_back(s);
  ImuSample<T> pad = in.back();
  for (int k = 0; k < r.delay(); ++k) {
    pad.time_us += 5000;
    if (r.push(pad, s)) out.push_back(s);
  }
  out.resize(in.size());
  return out;
}

template <typename T>
double pitch_angle(const std::vector<ImuSample<T>>& s) {
  double a = 0;  // trapezoid, as the strapdown's rate average
  for (size_t k = 1; k < s.size(); ++k)
    a += 0.5 * double(s[k].gyro_b_radps.y() + s[k - 1].gyro_b_radps.y()) * double(s[k].time_us - s[k - 1].time_us) * 1e-6;
  return a;
}

template <typename T>
std::vector<ImuSample<T>> clip(std::vector<ImuSample<T>> s, double level) {
  for (auto& x : s)
    for (int a = 0; a < 3; ++a) {
      T& g = x.gyro_b_radps(a);
      if (g > T(level)) g = T(level);
      if (g < T(-level)) g = T(-level);
    }
  return s;
}

// The random tests' seeds (tests/support/test_seeds.h): two fixed; none has
// failed a sweep (MAGSTRIDE_TEST_SEEDS=1-2000: tools/sweep-tests).
class ClipRepairSeeded : public ::testing::TestWithParam<uint64_t> {};
INSTANTIATE_TEST_SUITE_P(Seeds, ClipRepairSeeded, ::testing::ValuesIn(testing::test_seeds({1, 2})),
                         testing::seed_name);

TEST(ClipRepair, BringsBackMostOfAClippedPeaksRotation) {
  // 11 rad/s over 0.15 s clipped at 9.15 at 200 Hz: 12 samples flat, ~0.08
  // rad of pitch lost, the GX5-25's 11-22-11-36-45 in kind.
  std::vector<double> truth;
  const auto exact = swing_peak<double>(11.0, 0.15, 200.0, 0.0, 1, &truth);
  const auto clipped = clip(exact, 9.15);
  ClipRepairConfig<double> cfg;
  cfg.gyro_radps = 9.1;
  cfg.max_run = 16;
  ClipRepair<double> r(cfg);
  EXPECT_EQ(r.delay(), 16 + 4);
  const auto fixed = run(r, clipped);
  const double lost = pitch_angle(clipped) - pitch_angle(exact);
  const double left = pitch_angle(fixed) - pitch_angle(exact);
  EXPECT_GT(lost, 0.07);
  EXPECT_LT(std::fabs(left), 0.1 * lost) << "lost " << lost << " rad, left " << left;
  EXPECT_EQ(r.gyro_counters().runs_repaired, 1u);
  EXPECT_EQ(r.gyro_counters().runs_passed, 0u);
  for (size_t k = 0; k < fixed.size(); ++k) {
    EXPECT_EQ(fixed[k].time_us, clipped[k].time_us);
    // Only raised, only where clipped, the other axes untouched.
    EXPECT_LE(fixed[k].gyro_b_radps.y(), clipped[k].gyro_b_radps.y());
    if (std::fabs(clipped[k].gyro_b_radps.y()) < 9.1) {
      EXPECT_EQ(fixed[k].gyro_b_radps.y(), clipped[k].gyro_b_radps.y());
    }
    EXPECT_EQ(fixed[k].gyro_b_radps.x(), clipped[k].gyro_b_radps.x());
    EXPECT_EQ(fixed[k].accel_b_mps2, clipped[k].accel_b_mps2);
    // Never beyond the true peak by more than a few percent of it.
    EXPECT_GT(fixed[k].gyro_b_radps.y(), -11.0 * 1.05);
  }
}

TEST_P(ClipRepairSeeded, RandomPeaksAtBothRatesInFloat) {
  // Random peaks (10-12 rad/s, 0.1-0.16 s wide: clipped for 25-80 ms;
  // timestamp jitter up to 0.1 of a sample) clipped at 9.15, in float as on the MCU, at 200 and 400 Hz
  // with the default 80 ms runs. What the repair leaves is a fraction of
  // what the clip lost.
  const uint32_t seed = static_cast<uint32_t>(GetParam());
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> amp(10.0, 12.0), width(0.1, 0.16);
  for (double rate : {200.0, 400.0}) {
    ClipRepairConfig<float> cfg;
    cfg.gyro_radps = 9.1f;
    cfg.max_run = int(std::lround(0.08 * rate));
    double worst = 0;
    int repaired = 0;
    for (int trial = 0; trial < 100; ++trial) {
      const double a = amp(rng), w = width(rng);
      const auto exact = swing_peak<float>(a, w, rate, 0.1 / rate, rng(), nullptr);
      const auto clipped = clip(exact, 9.15);
      ClipRepair<float> r(cfg);
      const auto fixed = run(r, clipped);
      const double lost = pitch_angle(clipped) - pitch_angle(exact);
      if (r.gyro_counters().runs_passed > 0) {
        // Passed on as read: exactly the clipped data.
        for (size_t k = 0; k < fixed.size(); ++k)
          ASSERT_EQ(fixed[k].gyro_b_radps, clipped[k].gyro_b_radps) << k << " of " << fixed.size() << " t " << fixed[k].time_us << " " << clipped[k].time_us;
        continue;
      }
      ++repaired;
      const double left = std::fabs(pitch_angle(fixed) - pitch_angle(exact));
      worst = std::max(worst, left / lost);
      EXPECT_LT(left, 0.25 * lost) << "seed " << seed << " rate " << rate << " amp " << a << " width " << w;
    }
    EXPECT_GT(repaired, 80) << "seed " << seed << " rate " << rate;
    std::printf("rate %.0f Hz: %d of 100 peaks repaired, worst left %.3f of the lost rotation (seed %u)\n", rate,
                repaired, worst, seed);
  }
}

TEST(ClipRepair, UnclippedDataPassesBitForBitAndOffMeansNoDelay) {
  const auto exact = swing_peak<float>(8.0, 0.2, 200.0, 0.0, 2, nullptr);
  ClipRepairConfig<float> cfg;
  cfg.gyro_radps = 9.1f;
  ClipRepair<float> on(cfg);
  const auto a = run(on, exact);
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].time_us, exact[k].time_us);
    EXPECT_EQ(a[k].gyro_b_radps, exact[k].gyro_b_radps);
  }
  EXPECT_EQ(on.gyro_counters().runs_repaired, 0u);

  ClipRepair<float> off{ClipRepairConfig<float>{}};
  EXPECT_FALSE(off.enabled());
  EXPECT_EQ(off.delay(), 0);
  ImuSample<float> s;
  const auto clipped = clip(swing_peak<float>(11.0, 0.2, 200.0, 0.0, 3, nullptr), 9.15);
  for (const auto& x : clipped) {
    ASSERT_TRUE(off.push(x, s));
    EXPECT_EQ(s.time_us, x.time_us);
    EXPECT_EQ(s.gyro_b_radps, x.gyro_b_radps);
  }
}

TEST(ClipRepair, WhatItCannotRepairItPassesOnAndCounts) {
  // A plateau longer than max_run, and a stream that starts clipped.
  ClipRepairConfig<double> cfg;
  cfg.gyro_radps = 9.1;
  cfg.max_run = 8;
  {
    const auto clipped = clip(swing_peak<double>(14.0, 0.3, 200.0, 0.0, 4, nullptr), 9.15);
    ClipRepair<double> r(cfg);
    const auto out = run(r, clipped);
    for (size_t k = 0; k < out.size(); ++k) EXPECT_EQ(out[k].gyro_b_radps, clipped[k].gyro_b_radps);
    EXPECT_EQ(r.gyro_counters().runs_passed, 1u);
    EXPECT_EQ(r.gyro_counters().runs_repaired, 0u);
  }
  {
    std::vector<ImuSample<double>> s(12);
    for (size_t k = 0; k < s.size(); ++k) {
      s[k].time_us = int64_t(k) * 5000;
      s[k].gyro_b_radps = Vec3<double>(0, k < 3 ? -9.15 : -7.0 + 0.1 * double(k), 0);
    }
    ClipRepair<double> r(cfg);
    const auto out = run(r, s);
    for (size_t k = 0; k < out.size(); ++k) EXPECT_EQ(out[k].gyro_b_radps, s[k].gyro_b_radps);
    EXPECT_EQ(r.gyro_counters().runs_passed, 1u);
  }
}

// An offline statement of the rule, on the whole stream at once: runs are
// clipped samples of one sign with at most one unclipped between; a run is
// repaired if it is at most max_run long, two samples precede it and two
// follow it, the first of those after it not clipped (a clip of the other
// sign right after it leaves no points), the two before it not the end of a
// run of the other sign that was left clipped, no outage falls between its
// first sample and its close (the sample at which the class decides it: two
// after its end, or the other sign's clip), its samples (and the four points)
// are evenly spaced (no interval over twice another) and the cubic stays
// within twice the clip. Points are read as repaired so far (a run right
// after one of the other sign takes that one's repaired end), the clip test
// on the readings. The arithmetic is the class's, in the same order, so the
// outputs must match bit for bit.
// Channels 0-2 are the gyro's axes, 3-5 the accelerometer's, each with its
// level (0: not repaired).
struct Reference {
  std::vector<ImuSample<double>> out;
  ClipCounters counters[2];  // gyro, accelerometer
};

double& channel(ImuSample<double>& s, int c) { return c < 3 ? s.gyro_b_radps(c) : s.accel_b_mps2(c - 3); }
double channel(const ImuSample<double>& s, int c) { return c < 3 ? s.gyro_b_radps(c) : s.accel_b_mps2(c - 3); }

// `outage_after`: drop_open_runs() is called after these samples' push.
Reference reference_repair(std::vector<ImuSample<double>> s, const double (&levels)[6], int max_run,
                           const std::vector<int>& outage_after) {
  Reference r;
  const int n = int(s.size());
  for (int a = 0; a < 6; ++a) {
    const double clip = levels[a];
    if (!(clip > 0)) continue;
    ClipCounters& counters = r.counters[a / 3];
    const std::vector<ImuSample<double>> in = s;  // the readings, for the clip test
    auto sign = [&](int k) {
      const double v = channel(in[size_t(k)], a);
      return v >= clip ? 1 : (v <= -clip ? -1 : 0);
    };
    auto clipped = [&](int k) { return sign(k) != 0; };
    int k = 0;
    int prev_last = -10;         // the last run's last sample
    bool prev_repaired = false;  // and whether it was repaired
    while (k < n) {
      if (!clipped(k)) {
        ++k;
        continue;
      }
      const int first = k;
      const int run_sign = sign(k);
      int last = k;
      while (last + 1 < n && (sign(last + 1) == run_sign || (sign(last + 1) == 0 && last + 2 < n && sign(last + 2) == run_sign)))
        last += sign(last + 1) == run_sign ? 1 : 2;
      k = last + 1;
      const bool after_other = first - prev_last <= 2 && !prev_repaired;  // (a run that close is of the other sign)
      prev_last = last;
      prev_repaired = false;
      const int len = last - first + 1;
      const bool decided = last + 2 < n;
      if (!decided) continue;  // (the streams end unclipped: every run ends)
      const int close = clipped(last + 1) ? last + 1 : last + 2;
      bool outage = false;
      for (int g : outage_after) outage = outage || (g >= first && g < close);
      if (len > max_run || outage || first < 2 || clipped(last + 1) || after_other) {
        ++counters.runs_passed;
        continue;
      }
      int64_t dt_min = INT64_MAX, dt_max = 0;
      for (int i = first - 2; i < last + 2; ++i) {
        const int64_t dt = in[size_t(i + 1)].time_us - in[size_t(i)].time_us;
        dt_min = std::min(dt_min, dt);
        dt_max = std::max(dt_max, dt);
      }
      bool ok = dt_min > 0 && dt_max <= 2 * dt_min;
      const int idx[4] = {first - 2, first - 1, last + 1, last + 2};
      const int64_t t0 = in[size_t(idx[0])].time_us;
      double t[4], y[4];
      for (int i = 0; i < 4; ++i) {
        t[i] = double(in[size_t(idx[i])].time_us - t0) * 1e-6;
        y[i] = channel(s[size_t(idx[i])], a);
      }
      std::vector<double> p;
      for (int j = last; ok && j >= first; --j) {  // the class goes newest first
        const double tj = double(in[size_t(j)].time_us - t0) * 1e-6;
        double v = 0;
        for (int i = 0; i < 4; ++i) {
          double l = 1;
          for (int m = 0; m < 4; ++m)
            if (m != i) l *= (tj - t[m]) / (t[i] - t[m]);
          v += y[i] * l;
        }
        ok = v <= 2 * clip && v >= -2 * clip;
        p.push_back(v);
      }
      if (!ok) {
        ++counters.runs_passed;
        continue;
      }
      ++counters.runs_repaired;
      prev_repaired = true;
      for (int j = last, q = 0; j >= first; --j, ++q) {
        double& g = channel(s[size_t(j)], a);
        if ((g > 0 && p[size_t(q)] > g) || (g < 0 && p[size_t(q)] < g)) {
          g = p[size_t(q)];
          ++counters.samples_raised;
        }
      }
    }
  }
  r.out = s;
  return r;
}

// Equal, or both NaN (a NaN reading passes through untouched).
bool same(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

TEST_P(ClipRepairSeeded, MatchesTheOfflineRuleBitForBit) {
  // Random streams: plateaus of random length on random channels and signs,
  // single samples, runs next to each other and one sample apart (merged
  // when of one sign, split when not) and two apart (not merged),
  // runs at the stream's start, longer than max_run (1..32, the production
  // 16 and the full ring among them), unevenly spaced, outages, NaN and
  // infinite readings; the gyro at 9.1 rad/s or off, each accelerometer axis
  // off, at 62.5 or at 40 m/s^2 (a channel that is off keeps its peaks
  // whatever their size).
  const uint32_t seed = static_cast<uint32_t>(GetParam());
  std::mt19937 rng(seed);
  uint32_t repaired = 0, passed = 0, accel_repaired = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const int max_run = 1 + int(rng() % ClipRepair<double>::kMaxRun);
    const int n = 8 + int(rng() % 90);
    const double gyro_level = rng() % 8 == 0 ? 0.0 : 9.1;
    double levels[6] = {gyro_level, gyro_level, gyro_level, 0, 0, 0};
    const double accel_choice[3] = {0.0, 62.5, 40.0};
    for (int a = 3; a < 6; ++a) levels[a] = accel_choice[rng() % 3];
    std::vector<ImuSample<double>> s(static_cast<size_t>(n));
    int64_t t = 0;
    for (int k = 0; k < n; ++k) {
      t += (rng() % 20 == 0) ? int64_t(1 + rng() % 12000) : 5000;
      s[size_t(k)].time_us = t;
      for (int a = 0; a < 6; ++a) {
        const double span = a < 3 ? 8.0 : (levels[a] > 0 ? 0.9 * levels[a] : 80.0);
        channel(s[size_t(k)], a) = span * (-1.0 + 2.0 * double(rng() % 1000) / 1000.0);
      }
    }
    for (int a = 0; a < 6; ++a) {
      const double clip = levels[a] > 0 ? levels[a] : (a < 3 ? 9.1 : 62.5);  // plateaus on an off channel too
      int k = int(rng() % 4);
      while (k < n - 3) {
        if (rng() % 3 == 0) {
          const int len = 1 + int(rng() % (max_run + 3));
          const double sign = rng() % 2 ? 1.0 : -1.0;
          for (int j = k; j < std::min(k + len, n - 3); ++j)
            channel(s[size_t(j)], a) = sign * clip * (1.0 + 0.01 * double(rng() % 10) / 10.0);
          k += len + int(rng() % 4);  // 0: the next plateau right after (merged, or a sign flip)
        } else {
          ++k;
        }
      }
      // Now and then a reading that is not a number or infinite, before the
      // stream's last few (which stay plain so that every run ends).
      if (rng() % 10 == 0) {
        const double odd[3] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                               -std::numeric_limits<double>::infinity()};
        channel(s[size_t(rng() % size_t(n - 3))], a) = odd[rng() % 3];
      }
    }
    std::vector<int> outage_after;
    if (rng() % 4 == 0) outage_after.push_back(int(rng() % size_t(n - 3)));
    ClipRepairConfig<double> cfg;
    cfg.gyro_radps = levels[0];
    cfg.accel_mps2 = Vec3<double>(levels[3], levels[4], levels[5]);
    cfg.max_run = max_run;
    ClipRepair<double> r(cfg);
    if (!r.enabled()) continue;
    // Flushed as run() does, and the reference sees the same padded stream.
    std::vector<ImuSample<double>> padded = s;
    for (int k = 0; k < r.delay(); ++k) {
      ImuSample<double> p = padded.back();
      p.time_us += 5000;
      padded.push_back(p);
    }
    std::vector<ImuSample<double>> got;
    ImuSample<double> o;
    for (int k = 0; k < int(padded.size()); ++k) {
      if (r.push(padded[size_t(k)], o)) got.push_back(o);
      for (int g : outage_after)
        if (g == k) r.drop_open_runs();
    }
    ASSERT_GE(got.size(), s.size());
    const Reference want = reference_repair(padded, levels, max_run, outage_after);
    for (size_t k = 0; k < s.size(); ++k) {
      ASSERT_EQ(got[k].time_us, s[k].time_us) << "seed " << seed << " trial " << trial << " sample " << k;
      for (int a = 0; a < 6; ++a)
        ASSERT_TRUE(same(channel(got[k], a), channel(want.out[k], a)))
            << "seed " << seed << " trial " << trial << " sample " << k << " channel " << a << " max_run " << max_run
            << ": " << channel(got[k], a) << " vs " << channel(want.out[k], a);
    }
    const ClipCounters* have[2] = {&r.gyro_counters(), &r.accel_counters()};
    for (int i = 0; i < 2; ++i) {
      ASSERT_EQ(have[i]->runs_repaired, want.counters[i].runs_repaired) << "seed " << seed << " trial " << trial;
      ASSERT_EQ(have[i]->runs_passed, want.counters[i].runs_passed) << "seed " << seed << " trial " << trial;
      ASSERT_EQ(have[i]->samples_raised, want.counters[i].samples_raised) << "seed " << seed << " trial " << trial;
      repaired += have[i]->runs_repaired;
      passed += have[i]->runs_passed;
    }
    accel_repaired += r.accel_counters().runs_repaired;
  }
  // The streams reach both outcomes often, on both sensors.
  EXPECT_GT(repaired, 1000u) << "seed " << seed;
  EXPECT_GT(passed, 1000u) << "seed " << seed;
  EXPECT_GT(accel_repaired, 300u) << "seed " << seed;
  std::printf("%u runs repaired (%u accelerometer), %u passed as read (seed %u)\n", repaired, accel_repaired, passed,
              seed);
}

TEST(ClipRepair, UnevenSpacingOrAnOutagePassesTheRunAsRead) {
  ClipRepairConfig<double> cfg;
  cfg.gyro_radps = 9.1;
  cfg.max_run = 16;
  const auto clipped = clip(swing_peak<double>(11.0, 0.15, 200.0, 0.0, 5, nullptr), 9.15);
  int first = -1;
  for (size_t k = 0; k < clipped.size(); ++k)
    if (first < 0 && clipped[k].gyro_b_radps.y() <= -9.1) first = int(k);
  ASSERT_GT(first, 2);
  {
    // A before-point 1 us from the next: the cubic would shoot to -5000 rad/s.
    auto s = clipped;
    s[size_t(first - 2)].time_us = s[size_t(first - 1)].time_us - 1;
    ClipRepair<double> r(cfg);
    const auto out = run(r, s);
    for (size_t k = 0; k < out.size(); ++k) EXPECT_EQ(out[k].gyro_b_radps, s[k].gyro_b_radps) << k;
    EXPECT_EQ(r.gyro_counters().runs_passed, 1u);
    EXPECT_EQ(r.gyro_counters().runs_repaired, 0u);
  }
  {
    // An outage inside the run: what follows it is no continuation.
    ClipRepair<double> r(cfg);
    std::vector<ImuSample<double>> out;
    ImuSample<double> o;
    for (size_t k = 0; k < clipped.size(); ++k) {
      if (int(k) == first + 3) r.drop_open_runs();
      if (r.push(clipped[k], o)) out.push_back(o);
    }
    for (size_t k = 0; k < out.size(); ++k) EXPECT_EQ(out[k].gyro_b_radps, clipped[k].gyro_b_radps) << k;
    EXPECT_EQ(r.gyro_counters().runs_passed, 1u);
    EXPECT_EQ(r.gyro_counters().runs_repaired, 0u);
  }
  {
    // A positive peak on x: the same repair with the other sign and axis.
    auto s = clipped;
    for (auto& x : s) x.gyro_b_radps = Vec3<double>(-x.gyro_b_radps.y(), 0.2, 0.1);
    ClipRepair<double> r(cfg);
    const auto out = run(r, s);
    EXPECT_EQ(r.gyro_counters().runs_repaired, 1u);
    double raised = 0;
    for (size_t k = 0; k < out.size(); ++k) raised = std::max(raised, out[k].gyro_b_radps.x() - s[k].gyro_b_radps.x());
    EXPECT_GT(raised, 1.0);
  }
}

TEST(ClipRepair, FootNavigatorReportsItInItsDelay) {
  // The repair sits before the detector: delay() is both, and every output
  // is about the sample delay() steps back (the callers index by it).
  FootNavConfig<float> cfg;
  cfg.detector.gravity_mps2 = 9.81f;
  FootNavigator<float> plain(cfg);
  cfg.clip.gyro_radps = 9.1f;
  cfg.clip.max_run = 16;
  FootNavigator<float> nav(cfg);
  EXPECT_EQ(nav.delay(), plain.delay() + 20);
  ASSERT_LE(nav.delay(), FootNavigator<float>::kMaxDelay);
  int valid = 0;
  for (int k = 0; k < 400; ++k) {
    ImuSample<float> s;
    s.time_us = int64_t(k) * 5000;
    s.accel_b_mps2 = Vec3<float>(0.1f, 0.2f, 9.8f);
    const FootOutput<float> o = nav.step(s);
    if (k < nav.delay()) {
      EXPECT_FALSE(o.valid) << k;
      continue;
    }
    ASSERT_TRUE(o.valid) << k;
    EXPECT_EQ(o.time_us, int64_t(k - nav.delay()) * 5000);
    ++valid;
  }
  EXPECT_EQ(valid, 400 - nav.delay());
  EXPECT_TRUE(nav.aligned());
}

}  // namespace
}  // namespace magstride
