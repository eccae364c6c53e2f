// The navigation's settings, each once: name, unit, default, valid range,
// help and where it applies, and how it is written into and read from a
// PipelineConfig<T>. magstride-eval's --set, the per-sensor .nav files, its
// --help and --list-settings, default_pipeline_config, cast_config and the
// SIL stream's configuration all go through this table, so that a setting
// added here reaches every one of them (docs/navigation.md for the values).
//
// A value is given in the setting's unit; a time in seconds becomes the
// member's microseconds, or its samples at the stream's rate. Settings of the
// feet apply to both feet.
#pragma once

#include <cstdint>

#include "common/pipeline/nav_pipeline.h"

namespace magstride {

enum class SettingScope : uint8_t {
  kFilter,      // the error-state filter and the strapdown
  kDetector,    // the zero-velocity detector
  kStance,      // the stance segmenter
  kAlignment,   // the start-up alignment
  kRocker,      // the rocker ZUPT
  kClipRepair,  // the clipped-sample repair
  kScreen,      // the sample screen
  kCorrection,  // the magnet correction
  kSearch,      // the correction's search after a lost lock
  kFit,         // the T_c/C_c fit
  kGeometry,    // the boots' magnet and magnetometer (per boot, not tuned)
  kEvaluation,  // applied by magstride-eval, not a PipelineConfig member
};
// "filter", "detector", ..., "clip repair", ...
const char* setting_scope_name(SettingScope scope);

enum class SettingKind : uint8_t { kReal, kInteger, kFlag };

// How a value in the setting's unit becomes the member's (its raw value).
enum class SettingConversion : uint8_t {
  kNone,
  kMicroseconds,  // s -> us
  kWindow,        // s -> detector window samples at the rate (3..31)
  kFastWindow,    // s -> fast-gait window samples (0: none; at most 31)
  kClipRun,       // s -> clip repair's longest run (1..ClipRepair::kMaxRun)
};

// The member a setting lives in, by its raw value (as double: exact for
// every integer member); foot: which foot's member (ignored by settings that
// are not per foot). Null for kEvaluation's.
template <typename T>
using SettingRawGet = double (*)(const PipelineConfig<T>& cfg, int foot);
template <typename T>
using SettingRawSet = void (*)(PipelineConfig<T>& cfg, int foot, double raw);

struct SettingAccess {
  SettingRawGet<float> get_f = nullptr;
  SettingRawSet<float> set_f = nullptr;
  SettingRawGet<double> get_d = nullptr;
  SettingRawSet<double> set_d = nullptr;
  bool per_foot = false;
};

struct Setting {
  const char* name = "";
  const char* unit = "";      // "" for a pure number
  double default_value = 0;   // in `unit`
  double min = 0, max = 0;    // valid range, in `unit`
  bool above_min = false;     // true: the value must exceed min (min excluded)
  SettingKind kind = SettingKind::kReal;
  SettingScope where = SettingScope::kFilter;
  SettingConversion conversion = SettingConversion::kNone;
  const char* help = "";
  // The range said in words, for a message ("must be ..."); nullptr: from min and max.
  const char* range_words = nullptr;
  // nullptr: magstride-eval takes it from --set and a sensor's .nav; else
  // what sets it instead (an option of its own, the recording's sidecar).
  const char* set_by = nullptr;
  // nullptr: default_value; else a word for what the default depends on
  // (the help says more).
  const char* default_words = nullptr;
  SettingAccess access;

  bool in_config() const { return access.get_d != nullptr; }
};

int setting_count();
const Setting& setting_at(int index);
// nullptr for a name not in the table.
const Setting* find_setting(const char* name);
// Finite, within the range, and a whole number for integers and flags.
bool setting_value_ok(const Setting& s, double value);

// Writes `value` (the setting's unit; seconds converted at rate_hz) into
// cfg, into both feet for a setting of the feet. Nothing for a kEvaluation
// setting. The value is not checked: setting_value_ok first.
template <typename T>
void set_setting(const Setting& s, PipelineConfig<T>& cfg, double value, double rate_hz);
// The value cfg holds for the setting, in its unit (samples converted at
// rate_hz), from `foot` for a setting of the feet; NaN for a kEvaluation one.
template <typename T>
double get_setting(const Setting& s, const PipelineConfig<T>& cfg, double rate_hz, int foot = kLeftFoot);
// By name: false for an unknown name or a value out of range (nothing written).
template <typename T>
bool set_setting(const char* name, PipelineConfig<T>& cfg, double value, double rate_hz);

// Every setting's default_value written into cfg (at rate_hz).
void apply_setting_defaults(PipelineConfig<double>& cfg, double rate_hz);
// Every table setting of every foot copied from `from` to `to`, member to
// member (no rate: raw values); the rest of the configuration untouched.
template <typename T>
void copy_settings(const PipelineConfig<double>& from, PipelineConfig<T>& to);

extern template void set_setting<float>(const Setting&, PipelineConfig<float>&, double, double);
extern template void set_setting<double>(const Setting&, PipelineConfig<double>&, double, double);
extern template double get_setting<float>(const Setting&, const PipelineConfig<float>&, double, int);
extern template double get_setting<double>(const Setting&, const PipelineConfig<double>&, double, int);
extern template bool set_setting<float>(const char*, PipelineConfig<float>&, double, double);
extern template bool set_setting<double>(const char*, PipelineConfig<double>&, double, double);
extern template void copy_settings<float>(const PipelineConfig<double>&, PipelineConfig<float>&);
extern template void copy_settings<double>(const PipelineConfig<double>&, PipelineConfig<double>&);

}  // namespace magstride
