// The float configuration the firmware runs must carry every correction and
// fit setting of the double one it is made from (cast_config): 25 of 44 had
// fallen back to their defaults.
#include <gtest/gtest.h>

#include "common/pipeline/pipeline_defaults.h"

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

}  // namespace
}  // namespace magstride
