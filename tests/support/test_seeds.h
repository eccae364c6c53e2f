// The seeds a randomised test runs on, so that a CI run repeats.
//
// Each such test is a value-parameterised suite over seeds, in two lists:
//   ordinary seeds  a small fixed list (the test's own draw of a walk or of
//                   segments); MAGSTRIDE_TEST_SEEDS replaces it for a sweep
//   known seeds     every seed a sweep once found failing the test, each
//                   with the expectation it has now; always run, never swept
//                   (their suites end in KnownSeeds)
// MAGSTRIDE_TEST_SEEDS is "N", "FROM-TO" or a comma list of either
// ("1-200,824"); tools/sweep-tests runs a range and prints the seeds that
// failed. ctest runs the fixed lists only.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace magstride::testing {

// MAGSTRIDE_TEST_SEEDS parsed; empty if unset. A malformed value ends the
// program (a sweep must not pass for running nothing).
inline std::vector<uint64_t> swept_seeds() {
  const char* env = std::getenv("MAGSTRIDE_TEST_SEEDS");
  std::vector<uint64_t> out;
  if (env == nullptr || *env == '\0') return out;
  const std::string s(env);
  size_t pos = 0;
  while (pos < s.size()) {
    size_t comma = s.find(',', pos);
    if (comma == std::string::npos) comma = s.size();
    const std::string part = s.substr(pos, comma - pos);
    char* end = nullptr;
    const uint64_t from = std::strtoull(part.c_str(), &end, 10);
    uint64_t to = from;
    if (end != part.c_str() && *end == '-') to = std::strtoull(end + 1, &end, 10);
    if (part.empty() || *end != '\0' || to < from || to - from > 1000000) {
      std::fprintf(stderr, "MAGSTRIDE_TEST_SEEDS=%s: want N, FROM-TO or a comma list of them\n", env);
      std::exit(2);
    }
    for (uint64_t k = from; k <= to; ++k) out.push_back(k);
    pos = comma + 1;
  }
  return out;
}

// The ordinary seeds: `fixed`, or the sweep's.
inline std::vector<uint64_t> test_seeds(const std::vector<uint64_t>& fixed) {
  const std::vector<uint64_t> swept = swept_seeds();
  return swept.empty() ? fixed : swept;
}

// gtest's name for one seed's case: .../seed824.
inline std::string seed_name(const ::testing::TestParamInfo<uint64_t>& info) {
  return "seed" + std::to_string(info.param);
}

}  // namespace magstride::testing

// A suite of known seeds, always run as listed: `Suite` derives from `Base`
// (a ::testing::TestWithParam<uint64_t>), its cases Seeds/Suite.Test/seedN.
#define MAGSTRIDE_KNOWN_SEEDS_SUITE(Suite, Base, ...)                                                  \
  class Suite : public Base {};                                                                        \
  INSTANTIATE_TEST_SUITE_P(Seeds, Suite, ::testing::ValuesIn(std::vector<uint64_t>{__VA_ARGS__}),       \
                           ::magstride::testing::seed_name)
