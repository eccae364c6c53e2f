// Numeric options on a CLI11 command line, read with strtod.
//
// CLI11 reads a floating-point option with strtold and rounds the long double
// to double, which for some decimal texts lands one unit in the last place
// away from the double strtod gives. The simulator's output for a seed must
// not depend on that, so these options take the text and convert it here:
// the whole text, finite, and within [lo, hi]. A bad value throws
// CLI::ValidationError naming the option, which App::parse passes on.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>

#include <CLI/CLI.hpp>

namespace magstride::cli {

inline std::string short_number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

inline double finite_number(const std::string& option, const std::string& text, double lo, double hi) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || *end != '\0' || !std::isfinite(v))
    throw CLI::ValidationError(option, "'" + text + "' is not a number");
  if (v < lo || v > hi)
    throw CLI::ValidationError(option, "'" + text + "' is outside [" + short_number(lo) + ", " + short_number(hi) + "]");
  return v;
}

// A double option, `value` keeping its default when the option is absent.
inline CLI::Option* add_number(CLI::App& app, const std::string& name, double& value, const std::string& help,
                               double lo = -std::numeric_limits<double>::max(),
                               double hi = std::numeric_limits<double>::max()) {
  return app
      .add_option_function<std::string>(
          name, [&value, name, lo, hi](const std::string& text) { value = finite_number(name, text, lo, hi); }, help)
      ->type_name("X");
}

// An int option, read as a number and truncated toward zero.
inline CLI::Option* add_count(CLI::App& app, const std::string& name, int& value, const std::string& help) {
  return app
      .add_option_function<std::string>(
          name,
          [&value, name](const std::string& text) {
            value = static_cast<int>(finite_number(name, text, std::numeric_limits<int>::min(),
                                                   std::numeric_limits<int>::max()));
          },
          help)
      ->type_name("N");
}

// A random seed: a number that is a non-negative integer below 2^64.
inline CLI::Option* add_seed(CLI::App& app, uint64_t& seed, const std::string& help) {
  return app
      .add_option_function<std::string>(
          "--seed",
          [&seed](const std::string& text) {
            const double s = finite_number("--seed", text, -std::numeric_limits<double>::max(),
                                           std::numeric_limits<double>::max());
            if (s < 0 || s != std::floor(s) || s >= 0x1p64)
              throw CLI::ValidationError("--seed", "must be a non-negative integer");
            seed = static_cast<uint64_t>(s);
          },
          help)
      ->type_name("N");
}

}  // namespace magstride::cli
