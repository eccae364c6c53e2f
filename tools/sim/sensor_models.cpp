#include "tools/sim/sensor_models.h"

#include <cmath>

namespace magstride::sim {

namespace {
constexpr double kDeg = M_PI / 180.0;
constexpr double kG = 9.80665;

double quantise(double v, double lsb) { return lsb > 0.0 ? lsb * std::round(v / lsb) : v; }
}  // namespace

ImuSpec ImuSpec::from_params(const ParamsFile& p) {
  ImuSpec s;
  s.part = p.text("part");
  s.datasheet = p.text("datasheet");
  s.gyro.range = p.number("gyro_range_dps") * kDeg;
  s.gyro.lsb = p.number("gyro_lsb_dps") * kDeg;
  s.gyro.white_density = p.number("gyro_arw_deg_rthr") * kDeg / 60.0;  // deg/sqrt(h) -> rad/sqrt(s)
  s.gyro.bias_instability = p.number("gyro_bias_instability_deg_hr") * kDeg / 3600.0;
  s.gyro.bias_corr_time_s = p.number("gyro_bias_corr_time_s");
  s.gyro.turn_on_bias = p.number("gyro_turn_on_bias_dps") * kDeg;
  s.gyro.scale_error = p.number("gyro_scale_error");
  s.gyro.misalignment_rad = p.number("gyro_misalignment_deg") * kDeg;
  s.accel.range = p.number("accel_range_g") * kG;
  s.accel.lsb = p.number("accel_lsb_mg") * 1e-3 * kG;
  s.accel.white_density = p.number("accel_vrw_mps_rthr") / 60.0;  // m/s/sqrt(h) -> m/s^2/sqrt(Hz)
  s.accel.bias_instability = p.number("accel_bias_instability_ug") * 1e-6 * kG;
  s.accel.bias_corr_time_s = p.number("accel_bias_corr_time_s");
  s.accel.turn_on_bias = p.number("accel_turn_on_bias_mg") * 1e-3 * kG;
  s.accel.scale_error = p.number("accel_scale_error");
  s.accel.misalignment_rad = p.number("accel_misalignment_deg") * kDeg;
  s.timestamp_jitter_s = p.number("timestamp_jitter_us") * 1e-6;
  s.clock_error_ppm = p.number("clock_error_ppm");
  s.heel_strike_accel_mps2 = p.number("heel_strike_accel_g") * kG;
  s.heel_strike_freq_hz = p.number("heel_strike_freq_hz");
  s.heel_strike_decay_s = p.number("heel_strike_decay_s");
  return s;
}

TriadModel::TriadModel(const TriadSpec& spec, bool ideal, Rng& rng) : spec_(spec), ideal_(ideal) {
  if (ideal_) return;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      gain_(i, j) += i == j ? rng.normal(spec.scale_error) : rng.normal(spec.misalignment_rad);
    }
    turn_on_(i) = rng.normal(spec.turn_on_bias);
    gm_(i) = rng.normal(spec.bias_instability);
  }
}

Eigen::Vector3d TriadModel::measure(const Eigen::Vector3d& truth, double dt_s, Rng& rng) {
  if (ideal_) return truth;
  const double a = std::exp(-dt_s / spec_.bias_corr_time_s);
  const double q = spec_.bias_instability * std::sqrt(1.0 - a * a);
  const double sigma_white = spec_.white_density / std::sqrt(dt_s);
  Eigen::Vector3d y = gain_ * truth + turn_on_;
  for (int i = 0; i < 3; ++i) {
    gm_(i) = a * gm_(i) + q * rng.normal();
    double v = y(i) + gm_(i) + sigma_white * rng.normal();
    v = quantise(v, spec_.lsb);
    if (std::fabs(v) > spec_.range) {
      v = std::copysign(spec_.range, v);
      ++saturated_;
    }
    y(i) = v;
  }
  return y;
}

MagSpec MagSpec::from_params(const ParamsFile& p) {
  MagSpec s;
  s.part = p.text("part");
  s.datasheet = p.text("datasheet");
  s.range_uT = p.number("full_scale_gauss") * 100.0;
  s.lsb_uT = 100.0 / p.number("sensitivity_lsb_per_gauss");
  s.noise_rms_uT = Eigen::Vector3d(p.number("noise_rms_xy_mgauss"), p.number("noise_rms_xy_mgauss"),
                                   p.number("noise_rms_z_mgauss")) * 0.1;
  s.odr_hz = p.number("odr_hz");
  s.offset_sigma_uT = p.number("zero_gauss_offset_gauss") * 100.0;
  s.soft_iron_sigma = p.number("soft_iron_sigma");
  s.clock_error_ppm = p.number("clock_error_ppm");
  return s;
}

MagnetometerModel::MagnetometerModel(const MagSpec& spec, bool ideal, Rng& rng)
    : spec_(spec), ideal_(ideal) {
  period_s_ = 1.0 / spec.odr_hz;
  if (ideal_) return;
  period_s_ *= 1.0 + rng.normal(spec.clock_error_ppm * 1e-6);
  for (int i = 0; i < 3; ++i) {
    hard_iron_(i) = rng.normal(spec.offset_sigma_uT);
    for (int j = i; j < 3; ++j) {
      const double e = rng.normal(spec.soft_iron_sigma);
      soft_iron_(i, j) += e;
      if (j != i) soft_iron_(j, i) += e;  // soft iron is symmetric
    }
  }
}

Eigen::Vector3d MagnetometerModel::measure(const Eigen::Vector3d& field_sensor_uT, Rng& rng) {
  if (ideal_) return field_sensor_uT;
  Eigen::Vector3d y = soft_iron_ * field_sensor_uT + hard_iron_;
  for (int i = 0; i < 3; ++i) {
    double v = quantise(y(i) + rng.normal(spec_.noise_rms_uT(i)), spec_.lsb_uT);
    if (std::fabs(v) > spec_.range_uT) {
      v = std::copysign(spec_.range_uT, v);
      ++saturated_;
    }
    y(i) = v;
  }
  return y;
}

}  // namespace magstride::sim
