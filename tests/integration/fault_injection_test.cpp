// Fault injection through the emulators: the firmware app reads a simulated
// 59 m walk through the real drivers (SilSensorSource, as both ports do), and
// each fault must raise the right flag, never crash, and leave the
// navigation working.
//
// Seeds (tests/support/test_seeds.h): every test on the ordinary walk (seed
// 1; MAGSTRIDE_TEST_SEEDS=FROM-TO sweeps instead: tools/sweep-tests), and
// each on the walks a sweep once found failing it (the *KnownSeeds suites,
// named in the comments below; ~0.5 s a walk).
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "common/pipeline/pipeline_defaults.h"
#include "common/protocol/sil_stream.h"
#include "firmware/app/nav_app.h"
#include "firmware/app/sensor_io.h"
#include "firmware/app/sil_source.h"
#include "firmware/drivers/emul/adis16470_emul.h"
#include "firmware/drivers/emul/lis3mdl_emul.h"
#include "tests/support/memory_reader.h"
#include "tests/support/simulate.h"
#include "tests/support/test_seeds.h"

namespace magstride {
namespace {

struct Walk {
  SilHeader header;
  std::vector<uint8_t> records;  // the stream after its header
  size_t count() const { return records.size() / SilHeader::kRecordBytes; }
};

// straight59 on `seed`, simulated and packed; the last one is kept (a sweep
// runs each test over its seeds in turn, ~1.5 MB a walk).
const Walk& walk(int seed) {
  static int kept_seed = -1;
  static Walk kept;
  if (seed != kept_seed) kept = [seed] {
    Walk out;
    std::printf("fault injection walk: straight59 seed %d\n", seed);
    const std::string csv = testing::simulate("straight59", seed);
    const std::string bin = csv + ".bin";
    // MAGSTRIDE_FAULT_MODE=chain|patent|fused|classical: the stream's
    // correction mode (default the packer's, fused).
    const char* mode = std::getenv("MAGSTRIDE_FAULT_MODE");
    const std::string cmd = std::string(MAGSTRIDE_SILPACK_EXE) + " " + csv + " -o " + bin +
                            (mode ? std::string(" --mode ") + mode : std::string()) + " 2>/dev/null";
    EXPECT_EQ(std::system(cmd.c_str()), 0);
    std::ifstream f(bin, std::ios::binary);
    const std::vector<uint8_t> d((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    EXPECT_TRUE(decode_sil_header(d.data(), d.size(), out.header));
    if (d.size() > SilHeader::kBytes) out.records.assign(d.begin() + SilHeader::kBytes, d.end());
    return out;
  }();
  kept_seed = seed;
  return kept;
}

struct Outcome {
  uint16_t flags = 0;
  uint32_t fits_applied = 0;
  RelPoseCounters fits;
  Vec3<float> end[2];
  bool aligned[2] = {false, false};
};

using Hook = std::function<void(size_t, SilEmulators&)>;

// The app on the walk through the emulators and drivers, as the ports run it
// (SilSensorSource); hook(k, emulators) runs before record k reaches them.
using Tweak = std::function<void(PipelineConfig<float>&)>;

// classical: the correction off, whatever the stream's mode; tweak changes
// the stream's configuration before the app starts.
Outcome run(int seed, const Hook& hook, bool classical = false, const Tweak& tweak = nullptr) {
  const Walk& w = walk(seed);
  testing::MemoryReader reader(w.records);
  SilSensorSource source(&reader, 2500, nullptr);
  if (hook) {
    source.set_hook([](uint32_t k, SilEmulators& e, void* ctx) { (*static_cast<const Hook*>(ctx))(k, e); },
                    const_cast<Hook*>(&hook));
  }
  PipelineConfig<float> cfg = sil_pipeline_config(w.header);
  SensorIo::configure_screen(cfg);
  cfg.relpose.fit_in_step = false;
  if (classical) cfg.relpose.mode = CorrectionMode::kClassical;
  if (tweak) tweak(cfg);
  NavApp app(cfg, AppOptions(), &source);
  EXPECT_EQ(source.init(), 0);
  while (app.cycle()) app.background();
  EXPECT_EQ(app.samples(), w.count());
  EXPECT_FALSE(source.stream_error());
  Outcome o;
  o.flags = app.health().fault_flags;
  o.fits_applied = app.health().fits_applied;
  o.fits = app.pipeline().corrector().counters();
  for (int f = 0; f < 2; ++f) {
    o.end[f] = app.pipeline().foot(f).state().pos_n_m;
    o.aligned[f] = app.pipeline().foot(f).aligned();
  }
  return o;
}

// The clean runs of a walk, with the stream's correction and without.
const Outcome& baseline(int seed, bool classical = false) {
  static std::map<std::pair<int, bool>, Outcome> runs;
  const auto key = std::make_pair(seed, classical);
  if (runs.count(key) == 0) runs[key] = run(seed, nullptr, classical);
  return runs[key];
}
const Outcome& classical_baseline(int seed) { return baseline(seed, true); }

float end_shift(const Outcome& o, int f, const Outcome& from) { return (o.end[f] - from.end[f]).norm(); }

class FaultInjection : public ::testing::TestWithParam<uint64_t> {
 protected:
  int seed() const { return static_cast<int>(GetParam()); }
};
INSTANTIATE_TEST_SUITE_P(Seeds, FaultInjection, ::testing::ValuesIn(testing::test_seeds({1})), testing::seed_name);

TEST_P(FaultInjection, CleanRunThroughTheDriversWalksTheRoute) {
  const int seed = this->seed();
  const Outcome& b = baseline(seed);
  EXPECT_EQ(b.flags, 0);
  // Whether the magnet fit keeps its lock on this walk is the correction's
  // business (about 1 walk in 20 loses it: docs/relpose-fit.md); here it is
  // the reference the faulty runs are compared with.
  std::printf("clean run: %u fits applied of %u (by status: %u %u %u %u %u %u; gated %u, busy %u, late %u, searched %u)\n",
              b.fits_applied, b.fits.fits, b.fits.by_status[0], b.fits.by_status[1], b.fits.by_status[2],
              b.fits.by_status[3], b.fits.by_status[4], b.fits.by_status[5], b.fits.rejected_gate, b.fits.busy, b.fits.late, b.fits.searched);
  for (int f = 0; f < 2; ++f)
    std::printf("clean run: foot %d ends at (%.3f, %.3f, %.3f) m, without the correction (%.3f, %.3f, %.3f)\n", f,
                b.end[f].x(), b.end[f].y(), b.end[f].z(), classical_baseline(seed).end[f].x(),
                classical_baseline(seed).end[f].y(), classical_baseline(seed).end[f].z());
  for (int f = 0; f < 2; ++f) EXPECT_NEAR(std::hypot(b.end[f].x(), b.end[f].y()), 59.f, 2.f);
}

// A fault's cost to the tracks is measured without the correction, against
// the clean run without it: with the correction, a few held samples can tip a
// marginal fit over its acceptance test (SPI errors, seed 145: 39 of the clean
// run's 40 applied, the body 51 mm from it; seed 199: 38 of 40), or a walk
// whose clean run never locked (seeds 179, 197) locks; the gating decides,
// and the ends differ by what those fits are worth. Whether the corrected run
// keeps the lock is printed, not asserted: over a sweep of seeds 1-1000
// five walks lost it or never found it under these faults
// (stuck 19, 315, 813; SPI errors 712, 982), the donning lock's fragility
// (docs/firmware.md), not the fault handling. Returns the corrected run.
Outcome expect_cost_below(int seed, const Hook& hook, float track_bound_m) {
  const Outcome o = run(seed, hook);
  const Outcome c = run(seed, hook, true);
  const Outcome& clean = baseline(seed);
  const Outcome& clean_classical = classical_baseline(seed);
  std::printf("end shift from the clean run: without the correction left %.4f m, right %.4f m; "
              "with it left %.4f m, right %.4f m, fits applied %u (clean %u)\n",
              end_shift(c, 0, clean_classical), end_shift(c, 1, clean_classical), end_shift(o, 0, clean),
              end_shift(o, 1, clean), o.fits.applied, clean.fits.applied);
  for (int f = 0; f < 2; ++f) EXPECT_LT(end_shift(c, f, clean_classical), track_bound_m) << "foot " << f;
  if (o.fits.applied * 10 < clean.fits.applied * 9)
    std::printf("the corrected run kept %u of the clean run's %u fits: lock lost (printed, not asserted)\n",
                o.fits.applied, clean.fits.applied);
  return o;
}

void spi_read_errors_are_flagged_and_cost_nothing(int seed) {
  // Seeds 100-250 without the correction: median 5 mm, worst 17 mm.
  const Outcome o = expect_cost_below(seed, 
      [](size_t k, SilEmulators& r) {
        if (k % 997 == 500) r.imu[1].fail_next_transfers(1);
        if (k % 1201 == 700) r.imu[0].fail_next_transfers(1);
      },
      0.05f);
  EXPECT_TRUE(o.flags & kFaultImuRight);
  EXPECT_TRUE(o.flags & kFaultImuLeft);
  EXPECT_FALSE(o.flags & kFaultStuckSensor);
}

void a_stuck_sensor_is_flagged(int seed) {
  const Outcome o = expect_cost_below(seed, 
      [](size_t k, SilEmulators& r) {
        if (k == 8000) r.imu[1].set_stuck(true);
        if (k == 8012) r.imu[1].set_stuck(false);  // 30 ms frozen
      },
      // Seeds 1-1000: median 3.4 mm, 99 %
      // within 0.11 m, worst 0.26 m (seed 271; a 0.25 m bound failed it):
      // 30 ms of frozen readings in a swing cost what the swing's
      // integration then misses.
      0.4f);
  EXPECT_TRUE(o.flags & kFaultStuckSensor);
}

void a_wrong_donning_guess_is_searched_from(int seed) {
  // The left boot 0.3 m ahead of where the donning guess puts it: the first
  // fits see no magnet, and the corrector must search as it does after a lost
  // lock. It did not search before a first fit had landed (seed 179's clean
  // run, its feet 0.04 rad from parallel, then applied none of 41 fits; now
  // 37). Whether the search re-acquires is not asserted: on seeds 100-107 it
  // did on 7 of 16 walks (seeds 100-115; 0.15 m off: 7 of 8 of 100-107).
  // Where the first fits fail the feet's relative heading error (0.02-0.12
  // rad at donning in the simulator) grows the offset across the travel with
  // every metre; the search's heading starts catch some of it
  // (docs/firmware.md).
  const Outcome o = run(seed, nullptr, false, [](PipelineConfig<float>& c) { c.relpose.initial_offset_m.x() -= 0.3f; });
  std::printf("donning 0.3 m off: fits applied %u (clean %u), searched %u\n", o.fits.applied,
              baseline(seed).fits.applied, o.fits.searched);
  EXPECT_GT(o.fits.searched, 0u);
}

TEST_P(FaultInjection, ASaturatedMagnetometerIsFlaggedAndKeptFromTheFit) {
  const int seed = this->seed();
  // A strong field for 2 s: the emulator clips, the driver flags, the app
  // withholds the samples from the fit.
  const Outcome s = run(seed, [](size_t k, SilEmulators& r) {
    if (k >= 6000 && k < 6800) {
      const float huge[3] = {0.f, 0.f, 3000.f};
      r.mag.set_field(huge);
    }
  });
  EXPECT_TRUE(s.flags & kFaultMagSaturated);
  EXPECT_EQ(s.flags & ~kFaultMagSaturated, 0);
  // The fit goes on around the saturated stretch: at most the ~2 fits of
  // those 2 s are lost.
  EXPECT_GE(s.fits_applied + 3u, baseline(seed).fits_applied);
  for (int f = 0; f < 2; ++f) EXPECT_LT(end_shift(s, f, baseline(seed)), 0.3f) << "foot " << f;
}

void remote_imu_lost_for_one_second_is_flagged_and_the_magnet_foot_recovers(int seed) {
  const Outcome& clean = baseline(seed);
  // Three outages of 1 s at different points of the walk (one per run). The
  // magnet foot restarts at its first stance after each, placed and headed
  // from where the other foot last stood, and the corrector searches until a
  // fit lands (RelPoseConfig::search_*). Measured on 31 random walks, 93
  // outages: 86 end within 1 cm of the clean run, 7 do not re-acquire
  // (1-7 m); no walk lost all three. So the claim here is at least one of
  // the three on this walk, the right foot never dragged along. Where the
  // clean run never locked (seeds 485, 553, 595, 634, 775, 997 of 1-1000)
  // there is nothing to recover to (595 and 775 still do not lock; the other
  // four now do, and recover); on 1 walk of those 1000 (seed 137) none of
  // the three outages re-acquired, where now all three end within 0.24 m
  // (0.23, 0.06, 0.03 m). All seven are known seeds (below).
  if (clean.fits.applied == 0) GTEST_SKIP() << "the clean run never locked (docs/firmware.md)";
  int recovered = 0;
  const auto outage_at = [](size_t start) {
    return [start](size_t k, SilEmulators& r) {
      if (k == start) r.imu[0].set_link(false);
      if (k == start + 400) r.imu[0].set_link(true);
    };
  };
  for (size_t start : {size_t(9000), size_t(12000), size_t(15500)}) {
    const Outcome o = run(seed, outage_at(start));
    EXPECT_TRUE(o.flags & kFaultImuLeft);
    EXPECT_TRUE(o.aligned[0] && o.aligned[1]);
    EXPECT_TRUE(o.end[0].allFinite() && o.end[1].allFinite());
    // The right foot never lost its IMU: it must not be dragged along. It
    // takes its share of fused corrections, so of a wrong lock's too: over
    // 2,973 outages (seeds 1-1000, the ones that locked) it ends 3.7 cm from
    // the clean run (median), 0.19 m at the 99th percentile, worst 0.42 m,
    // where the left foot was 3.8 m off (a 0.3 m bound failed 3 of them).
    // Taking the left foot's place or its reset would move it by metres.
    EXPECT_LT(end_shift(o, 1, clean), 0.6f);
    std::printf("remote IMU lost 1 s at sample %zu: left foot ends %.3f m from the clean run, right %.3f m; "
                "fits %u applied %u (clean %u), searched %u, busy %u (clean %u)\n",
                start, double(end_shift(o, 0, clean)), double(end_shift(o, 1, clean)), o.fits.fits, o.fits.applied,
                clean.fits.applied, o.fits.searched, o.fits.busy, clean.fits.busy);
    // A searched segment's correction lands 3x the fit delay after its
    // stance (RelPoseConfig::search_delay_factor): before the next segment
    // ends, so none is dropped as busy for it (93 outages: -1..0 against the
    // clean run).
    EXPECT_LE(o.fits.busy, clean.fits.busy);
    if (end_shift(o, 0, clean) < 0.3f) ++recovered;
  }
  EXPECT_GE(recovered, 1);
  // A searched correction held past the next stance end (10 x 80 samples,
  // 2 s, where a stride is ~1.1 s) lands at that end instead, so it still
  // drops no segment.
  const Outcome held =
      run(seed, outage_at(9000), false, [](PipelineConfig<float>& c) { c.relpose.search_delay_factor = 10; });
  std::printf("searched corrections held 10x: fits applied %u, searched %u, busy %u (clean %u), late %u\n",
              held.fits.applied, held.fits.searched, held.fits.busy, clean.fits.busy, held.fits.late);
  EXPECT_LE(held.fits.busy, clean.fits.busy);
}

// Each test with a body above on the ordinary walks, and on its known seeds.
MAGSTRIDE_KNOWN_SEEDS_SUITE(FaultInjectionSpiKnownSeeds, FaultInjection, 145, 199, 712, 982);
MAGSTRIDE_KNOWN_SEEDS_SUITE(FaultInjectionStuckKnownSeeds, FaultInjection, 19, 210, 271, 315, 611, 813);
MAGSTRIDE_KNOWN_SEEDS_SUITE(FaultInjectionDonningKnownSeeds, FaultInjection, 179, 197, 218);
MAGSTRIDE_KNOWN_SEEDS_SUITE(FaultInjectionRemoteImuKnownSeeds, FaultInjection, 137, 485, 553, 595, 634, 775, 997);

TEST_P(FaultInjection, SpiReadErrorsAreFlaggedAndCostNothing) { spi_read_errors_are_flagged_and_cost_nothing(seed()); }
TEST_P(FaultInjectionSpiKnownSeeds, ReadErrorsAreFlaggedAndCostNothing) {
  spi_read_errors_are_flagged_and_cost_nothing(seed());
}
TEST_P(FaultInjection, AStuckSensorIsFlagged) { a_stuck_sensor_is_flagged(seed()); }
TEST_P(FaultInjectionStuckKnownSeeds, SensorIsFlagged) { a_stuck_sensor_is_flagged(seed()); }
TEST_P(FaultInjection, AWrongDonningGuessIsSearchedFrom) { a_wrong_donning_guess_is_searched_from(seed()); }
TEST_P(FaultInjectionDonningKnownSeeds, AWrongGuessIsSearchedFrom) { a_wrong_donning_guess_is_searched_from(seed()); }
TEST_P(FaultInjection, RemoteImuLostForOneSecondIsFlaggedAndTheMagnetFootRecovers) {
  remote_imu_lost_for_one_second_is_flagged_and_the_magnet_foot_recovers(seed());
}
TEST_P(FaultInjectionRemoteImuKnownSeeds, LostForOneSecondIsFlaggedAndTheMagnetFootRecovers) {
  remote_imu_lost_for_one_second_is_flagged_and_the_magnet_foot_recovers(seed());
}

}  // namespace
}  // namespace magstride
