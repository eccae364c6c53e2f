// The float configuration the firmware runs must carry every setting of the
// double one it is made from (cast_config): 25 of the 44 correction and fit
// settings had fallen back to their defaults. And the settings table
// (common/pipeline/settings.h) is the configuration's: its defaults are
// default_pipeline_config's, each setting reaches its member, and
// magstride-eval --list-settings prints every one.
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <sstream>
#include <string>

#include "common/pipeline/pipeline_defaults.h"
#include "common/pipeline/settings.h"
#include "tools/eval/evaluation.h"

namespace magstride {
namespace {

TEST(CastConfig, EveryCorrectionAndFitSettingArrivesInFloat) {
  PipelineConfig<double> d;
  RelPoseConfig<double>& r = d.relpose;
  const RelPoseConfig<double> defaults;
  // Every member a value its default is not (each distinct, so that two
  // members swapped in the cast fail too).
  r.mode = CorrectionMode::kChain;
  r.magnet_pos_left_body_m = Eigen::Vector3d(0.011, 0.012, 0.013);
  r.C_left_body_from_magnet = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix();
  r.magnetometer_pos_right_body_m = Eigen::Vector3d(0.021, 0.022, 0.023);
  r.magnet_moment_Am2 = 1.25;
  r.initial_offset_m = Eigen::Vector3d(0.031, 0.032, 0.033);
  r.initial_pos_sigma_m = 0.041;
  r.initial_yaw_sigma_rad = 0.042;
  r.initial_relative_yaw_rad = 0.043;
  r.gate_chi2 = 1.0;
  r.max_correction_m = 0.051;
  r.max_correction_rad = 0.052;
  r.reacquire_correction_m = 0.053;
  r.max_feet_apart_m = 2.71;
  r.search_step_m = 0.061;
  r.search_steps = 7;
  r.search_cross_steps = 8;
  r.search_heading_step_rad = 0.062;
  r.search_heading_steps = 9;
  r.search_heading_max_reach_m = 0.063;
  r.search_starts_per_segment = 10;
  r.search_coarse_iterations = 11;
  r.search_after_failures = 12;
  r.sensor_swing_fits = !defaults.sensor_swing_fits;
  r.fused_both_feet = !defaults.fused_both_feet;
  r.patent_step4_yaw = !defaults.patent_step4_yaw;
  r.patent_share_heading = !defaults.patent_share_heading;
  r.apply_delay_samples = 13;
  r.search_delay_factor = 14;
  r.fit_in_step = !defaults.fit_in_step;
  RelPoseFitConfig<double>& f = r.fit;
  f.variant = FitVariant::kGeomagneticResidual;
  f.iterations = 15;
  f.lambda0 = 0.071;
  f.min_signal_uT = 0.072;
  f.saturation_uT = 0.073;
  f.noise_uT = 0.074;
  f.model_rel_error = 0.075;
  f.huber_k = 0.076;
  f.prior_rot_rad = 0.077;
  f.max_pos_sigma_m = 0.078;
  f.max_rms_norm = 0.079;
  f.min_samples = 16;
  f.track_turns_about_vertical = !defaults.fit.track_turns_about_vertical;
  f.still_sensor_turns = !defaults.fit.still_sensor_turns;

  const RelPoseConfig<float> c = cast_config<float>(d).relpose;
  EXPECT_EQ(c.mode, r.mode);
  EXPECT_TRUE(c.magnet_pos_left_body_m.isApprox(r.magnet_pos_left_body_m.cast<float>()));
  EXPECT_TRUE(c.C_left_body_from_magnet.isApprox(r.C_left_body_from_magnet.cast<float>()));
  EXPECT_TRUE(c.magnetometer_pos_right_body_m.isApprox(r.magnetometer_pos_right_body_m.cast<float>()));
  EXPECT_FLOAT_EQ(c.magnet_moment_Am2, 1.25f);
  EXPECT_TRUE(c.initial_offset_m.isApprox(r.initial_offset_m.cast<float>()));
  EXPECT_FLOAT_EQ(c.initial_pos_sigma_m, 0.041f);
  EXPECT_FLOAT_EQ(c.initial_yaw_sigma_rad, 0.042f);
  EXPECT_FLOAT_EQ(c.initial_relative_yaw_rad, 0.043f);
  EXPECT_FLOAT_EQ(c.gate_chi2, 1.0f);
  EXPECT_FLOAT_EQ(c.max_correction_m, 0.051f);
  EXPECT_FLOAT_EQ(c.max_correction_rad, 0.052f);
  EXPECT_FLOAT_EQ(c.reacquire_correction_m, 0.053f);
  EXPECT_FLOAT_EQ(c.max_feet_apart_m, 2.71f);
  EXPECT_FLOAT_EQ(c.search_step_m, 0.061f);
  EXPECT_EQ(c.search_steps, 7);
  EXPECT_EQ(c.search_cross_steps, 8);
  EXPECT_FLOAT_EQ(c.search_heading_step_rad, 0.062f);
  EXPECT_EQ(c.search_heading_steps, 9);
  EXPECT_FLOAT_EQ(c.search_heading_max_reach_m, 0.063f);
  EXPECT_EQ(c.search_starts_per_segment, 10);
  EXPECT_EQ(c.search_coarse_iterations, 11);
  EXPECT_EQ(c.search_after_failures, 12);
  EXPECT_EQ(c.sensor_swing_fits, r.sensor_swing_fits);
  EXPECT_EQ(c.fused_both_feet, r.fused_both_feet);
  EXPECT_EQ(c.patent_step4_yaw, r.patent_step4_yaw);
  EXPECT_EQ(c.patent_share_heading, r.patent_share_heading);
  EXPECT_EQ(c.apply_delay_samples, 13);
  EXPECT_EQ(c.search_delay_factor, 14);
  EXPECT_EQ(c.fit_in_step, r.fit_in_step);
  EXPECT_EQ(c.fit.variant, FitVariant::kGeomagneticResidual);
  EXPECT_EQ(c.fit.iterations, 15);
  EXPECT_FLOAT_EQ(c.fit.lambda0, 0.071f);
  EXPECT_FLOAT_EQ(c.fit.min_signal_uT, 0.072f);
  EXPECT_FLOAT_EQ(c.fit.saturation_uT, 0.073f);
  EXPECT_FLOAT_EQ(c.fit.noise_uT, 0.074f);
  EXPECT_FLOAT_EQ(c.fit.model_rel_error, 0.075f);
  EXPECT_FLOAT_EQ(c.fit.huber_k, 0.076f);
  EXPECT_FLOAT_EQ(c.fit.prior_rot_rad, 0.077f);
  EXPECT_FLOAT_EQ(c.fit.max_pos_sigma_m, 0.078f);
  EXPECT_FLOAT_EQ(c.fit.max_rms_norm, 0.079f);
  EXPECT_EQ(c.fit.min_samples, 16);
  EXPECT_EQ(c.fit.track_turns_about_vertical, r.fit.track_turns_about_vertical);
  EXPECT_EQ(c.fit.still_sensor_turns, r.fit.still_sensor_turns);
}

constexpr double kRateHz = 400.0;
constexpr double kLatitudeRad = 0.9;

// A value the setting takes that its default is not: for a time held in
// samples, a whole number of samples at kRateHz (so that it reads back as
// given); `salt` keeps the values of different settings apart.
double non_default_value(const Setting& s, int salt) {
  const double def = s.default_value;
  if (s.kind == SettingKind::kFlag) return def != 0.0 ? 0.0 : 1.0;
  if (s.conversion == SettingConversion::kWindow || s.conversion == SettingConversion::kFastWindow ||
      s.conversion == SettingConversion::kClipRun) {
    const double samples = std::round(def * kRateHz);
    return (samples >= 20 ? samples - 7 : samples + 2) / kRateHz;
  }
  if (s.kind == SettingKind::kInteger) return def + 1 <= s.max ? def + 1 : def - 1;
  const double step = 1.0 + 0.01 * (salt % 17 + 1);
  const double candidates[] = {def * step, def / step, s.min + (s.max - s.min) * 0.01 * (salt % 23 + 7),
                               0.5 * (s.min + s.max)};
  for (double v : candidates)
    if (v != def && setting_value_ok(s, v)) return v;
  return def;
}

// Every setting of the table at once, each to a value its default is not,
// in the double configuration; cast to float, the table's getter reads
// each back (as float) from each foot.
TEST(CastConfig, EverySettingOfTheTableArrivesInFloat) {
  PipelineConfig<double> d = default_pipeline_config(kRateHz, kLatitudeRad);
  int in_config = 0;
  for (int i = 0; i < setting_count(); ++i) {
    const Setting& s = setting_at(i);
    if (!s.in_config()) continue;
    ++in_config;
    const double v = non_default_value(s, i);
    ASSERT_NE(v, s.default_value) << s.name;
    ASSERT_TRUE(setting_value_ok(s, v)) << s.name << " = " << v;
    set_setting(s, d, v, kRateHz);
  }
  EXPECT_GE(in_config, 85);
  const PipelineConfig<float> f = cast_config<float>(d);
  for (int i = 0; i < setting_count(); ++i) {
    const Setting& s = setting_at(i);
    if (!s.in_config()) continue;
    const double v = non_default_value(s, i);
    const double in_double = get_setting(s, d, kRateHz);
    EXPECT_NEAR(in_double, v, 1e-12 * std::fabs(v)) << s.name;
    for (int foot = 0; foot < (s.access.per_foot ? kFootCount : 1); ++foot) {
      const double in_float = get_setting(s, f, kRateHz, foot);
      if (s.kind == SettingKind::kReal && s.conversion == SettingConversion::kNone) {
        EXPECT_EQ(in_float, double(float(v))) << s.name << ", foot " << foot;
      } else {
        EXPECT_DOUBLE_EQ(in_float, in_double) << s.name << ", foot " << foot;
      }
    }
  }
}

// Only the evaluation's own two are not in the configuration.
TEST(Settings, EveryOtherSettingIsAConfigurationMember) {
  std::set<std::string> outside;
  for (int i = 0; i < setting_count(); ++i)
    if (!setting_at(i).in_config()) outside.insert(setting_at(i).name);
  EXPECT_EQ(outside, (std::set<std::string>{"rocker", "donning_from_truth"}));
}

// The table's defaults are default_pipeline_config's, and the structs'
// initialisers agree with them but where default_pipeline_config sets its own.
TEST(Settings, DefaultsAreTheConfigurationsDefaults) {
  const PipelineConfig<double> cfg = default_pipeline_config(kRateHz, kLatitudeRad);
  const PipelineConfig<double> initialised;
  const std::set<std::string> set_by_defaults = {"adaptive", "adapt_split", "fast_window_s", "gyro_clip_max_run_s"};
  for (int i = 0; i < setting_count(); ++i) {
    const Setting& s = setting_at(i);
    EXPECT_TRUE(setting_value_ok(s, s.default_value)) << s.name;
    if (!s.in_config() || s.default_words != nullptr) continue;
    for (int foot = 0; foot < kFootCount; ++foot)
      EXPECT_DOUBLE_EQ(get_setting(s, cfg, kRateHz, foot), s.default_value) << s.name;
    if (set_by_defaults.count(s.name) == 0) {
      EXPECT_DOUBLE_EQ(get_setting(s, initialised, kRateHz), s.default_value) << s.name << " (struct initialiser)";
    }
  }
}

TEST(Settings, NamesAreUniqueAndEachHasHelp) {
  std::set<std::string> names;
  for (int i = 0; i < setting_count(); ++i) {
    const Setting& s = setting_at(i);
    EXPECT_TRUE(names.insert(s.name).second) << s.name << " twice";
    EXPECT_EQ(find_setting(s.name), &s);
    EXPECT_GT(std::string(s.help).size(), 5u) << s.name;
    EXPECT_LT(s.min, s.max) << s.name;
  }
  EXPECT_EQ(find_setting("no_such_setting"), nullptr);
  // Every name --set took before the table.
  for (const char* old : {"accel_noise", "gyro_noise", "accel_bias_rw", "gyro_bias_rw", "zupt_sigma", "zaru_sigma",
                          "init_tilt_sigma", "init_accel_bias_sigma", "init_gyro_bias_sigma", "sigma_accel",
                          "sigma_gyro", "min_stance_s", "zaru", "centered", "fit_delay_samples",
                          "search_delay_factor", "fit_variant", "align_gyro_sd_max", "align_s", "gravity", "adaptive",
                          "adapt_margin", "adapt_max", "adapt_block_s", "adapt_blocks", "window_s", "fast_window_s",
                          "step4", "both_feet", "patent_step4_yaw", "share_heading", "track_yaw",
                          "still_ambient_turns", "donning_from_truth", "forefoot_lever_x", "forefoot_lever_y",
                          "forefoot_lever_z", "rocker", "rocker_flat_rate", "gyro_clip", "gyro_clip_max_run_s",
                          "accel_clip_x", "accel_clip_y", "accel_clip_z", "accel_full_scale", "gyro_full_scale",
                          "mag_full_scale", "max_step_s"})
    EXPECT_TRUE(eval::is_known_param(old)) << old;
}

// magstride-eval --list-settings: one row per setting, its name, unit and
// default first.
TEST(Settings, ListSettingsPrintsEverySettingWithUnitAndDefault) {
  std::istringstream text(eval::settings_table_text());
  std::string line;
  std::set<std::string> listed;
  while (std::getline(text, line)) {
    if (line.empty() || line[0] == ' ') continue;  // a help's continuation
    std::istringstream row(line);
    std::string name, unit, def;
    row >> name >> unit >> def;
    const Setting* s = find_setting(name.c_str());
    if (s == nullptr) {
      EXPECT_EQ(name, "name") << line;  // the header
      continue;
    }
    listed.insert(name);
    EXPECT_EQ(unit, *s->unit ? s->unit : "-") << line;
    if (s->default_words == nullptr) {
      EXPECT_DOUBLE_EQ(std::stod(def), s->default_value) << line;
    }
  }
  EXPECT_EQ(int(listed.size()), setting_count());
}

// --set and a .nav are checked alike: unknown name, a setting another
// source sets, a value out of range; each message says which.
TEST(Settings, CheckParamSaysWhatIsWrong) {
  std::string error;
  EXPECT_TRUE(eval::check_param("gate_chi2", 30.0, error)) << error;
  EXPECT_FALSE(eval::check_param("gate_chi", 30.0, error));
  EXPECT_NE(error.find("unknown parameter 'gate_chi'"), std::string::npos) << error;
  EXPECT_FALSE(eval::check_param("correction_mode", 1.0, error));
  EXPECT_NE(error.find("--mode"), std::string::npos) << error;
  EXPECT_FALSE(eval::check_param("adapt_blocks", 10.0, error));
  EXPECT_NE(error.find("adapt_blocks must be an integer in [1, 9], got 10"), std::string::npos) << error;
  EXPECT_FALSE(eval::check_param("max_step_s", 0.0, error));
  EXPECT_NE(error.find("max_step_s must be positive"), std::string::npos) << error;
}

}  // namespace
}  // namespace magstride
