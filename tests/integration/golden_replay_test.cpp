// Behaviour changes are visible (PX4's change_indication idea): a fixed
// simulated walk replayed through the navigation, classical and fused, must
// give the committed footprints (each foot's estimated position at every
// stance start, printed to 0.1 mm) byte for byte. A refactor keeps them; a
// deliberate change regenerates the files and commits them with the reason:
//   MAGSTRIDE_UPDATE_GOLDEN=1 build/release/tests/accuracy_tests --gtest_filter='GoldenReplay.*'
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "host/recording/recording.h"
#include "tests/support/simulate.h"
#include "tools/eval/evaluation.h"

namespace magstride {
namespace {

std::vector<std::string> footprints(CorrectionMode mode) {
  rec::Recording r;
  std::string err;
  EXPECT_TRUE(rec::load_recording(testing::simulate("straight59", 7), r, err)) << err;
  eval::EvalOptions opt;
  opt.mode = mode;
  eval::EvalResult res;
  EXPECT_TRUE(eval::evaluate(r, opt, res, err)) << err;
  std::vector<std::string> rows;
  char buf[160];
  for (int f = 0; f < 2; ++f) {
    const auto& tr = res.feet[f];
    for (size_t k = 1; k < tr.stance.size(); ++k) {
      if (tr.stance[k] && !tr.stance[k - 1]) {
        std::snprintf(buf, sizeof buf, "%d,%.6f,%.4f,%.4f,%.4f", f, double(r.time_us[k]) * 1e-6,
                      tr.pos_world_m[k].x(), tr.pos_world_m[k].y(), tr.pos_world_m[k].z());
        rows.emplace_back(buf);
      }
    }
  }
  return rows;
}

void check_golden(CorrectionMode mode, const std::string& path) {
  const std::vector<std::string> rows = footprints(mode);
  ASSERT_GT(rows.size(), 60u);  // ~42 stances per foot over 59 m
  if (std::getenv("MAGSTRIDE_UPDATE_GOLDEN")) {
    std::ofstream o(path);
    o << "foot,t_s,x_m,y_m,z_m\n";
    for (const auto& row : rows) o << row << "\n";
    GTEST_SKIP() << "golden file rewritten: " << path;
  }
  std::ifstream in(path);
  ASSERT_TRUE(in.good()) << "no golden file " << path;
  std::string line;
  std::getline(in, line);
  std::vector<std::string> golden;
  while (std::getline(in, line)) golden.push_back(line);
  ASSERT_EQ(golden.size(), rows.size()) << "stance count changed; if deliberate, regenerate (see header)";
  double worst = 0.0;
  size_t differing = 0;
  for (size_t i = 0; i < rows.size(); ++i) {
    double a[5], b[5];
    std::sscanf(rows[i].c_str(), "%lf,%lf,%lf,%lf,%lf", &a[0], &a[1], &a[2], &a[3], &a[4]);
    std::sscanf(golden[i].c_str(), "%lf,%lf,%lf,%lf,%lf", &b[0], &b[1], &b[2], &b[3], &b[4]);
    ASSERT_EQ(a[0], b[0]);
    ASSERT_NEAR(a[1], b[1], 1e-6) << "stance " << i << " moved in time";
    for (int j = 2; j < 5; ++j) worst = std::max(worst, std::fabs(a[j] - b[j]));
    if (rows[i] != golden[i]) ++differing;
  }
  EXPECT_EQ(differing, 0u) << differing << " footprints differ, by up to " << worst
                           << " m; if deliberate, regenerate (see header) and say why in the commit";
}

TEST(GoldenReplay, Straight59Seed7ClassicalFootprintsUnchanged) {
  check_golden(CorrectionMode::kClassical, MAGSTRIDE_SOURCE_DIR "/tests/golden/straight59_seed7_footprints.csv");
}

TEST(GoldenReplay, Straight59Seed7FusedFootprintsUnchanged) {
  check_golden(CorrectionMode::kFused, MAGSTRIDE_SOURCE_DIR "/tests/golden/straight59_seed7_fused_footprints.csv");
}

}  // namespace
}  // namespace magstride
