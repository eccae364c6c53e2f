// The simulator's "true" sensors: richer than anything the estimator assumes.
//
// IMU triad:  y = sat(quant((I + S + M) x + b_on + b_gm(t) + n))
//   S: per-axis scale error, M: axis misalignment (off-diagonal), b_on: turn-on
//   bias, b_gm: first-order Gauss-Markov in-run bias, n: white noise from the
//   random-walk densities, quantisation to the output LSB, saturation at the
//   range. The estimator models only white noise and random-walk biases.
// Magnetometer: y = sat(quant(A b + h + n)), A soft iron, h hard iron
//   (zero-gauss offset), sampled at its own ODR.
#pragma once

#include <Eigen/Core>

#include "tools/common/params_file.h"
#include "tools/sim/random.h"

namespace magstride::sim {

struct TriadSpec {
  double range = 0.0, lsb = 0.0;          // SI units
  double white_density = 0.0;             // SI unit * sqrt(s)
  double bias_instability = 0.0, bias_corr_time_s = 100.0;
  double turn_on_bias = 0.0;
  double scale_error = 0.0, misalignment_rad = 0.0;
};

struct ImuSpec {
  std::string part, datasheet;
  TriadSpec accel, gyro;
  double timestamp_jitter_s = 0.0, clock_error_ppm = 0.0;
  double heel_strike_accel_mps2 = 0.0, heel_strike_freq_hz = 35.0, heel_strike_decay_s = 0.015;
  static ImuSpec from_params(const ParamsFile& p);  // throws on a missing key
};

class TriadModel {
 public:
  TriadModel(const TriadSpec& spec, bool ideal, Rng& rng);
  Eigen::Vector3d measure(const Eigen::Vector3d& truth, double dt_s, Rng& rng);
  const Eigen::Vector3d& turn_on_bias() const { return turn_on_; }
  uint64_t saturated_samples() const { return saturated_; }

 private:
  TriadSpec spec_;
  bool ideal_;
  Eigen::Matrix3d gain_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d turn_on_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d gm_ = Eigen::Vector3d::Zero();
  uint64_t saturated_ = 0;
};

struct MagSpec {
  std::string part, datasheet;
  double range_uT = 0.0, lsb_uT = 0.0;
  Eigen::Vector3d noise_rms_uT = Eigen::Vector3d::Zero();
  double odr_hz = 155.0, offset_sigma_uT = 0.0, soft_iron_sigma = 0.0, clock_error_ppm = 0.0;
  static MagSpec from_params(const ParamsFile& p);
};

class MagnetometerModel {
 public:
  MagnetometerModel(const MagSpec& spec, bool ideal, Rng& rng);
  Eigen::Vector3d measure(const Eigen::Vector3d& field_sensor_uT, Rng& rng);
  double period_s() const { return period_s_; }
  const Eigen::Vector3d& hard_iron_uT() const { return hard_iron_; }
  const Eigen::Matrix3d& soft_iron() const { return soft_iron_; }
  uint64_t saturated_samples() const { return saturated_; }

 private:
  MagSpec spec_;
  bool ideal_;
  double period_s_;
  Eigen::Matrix3d soft_iron_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d hard_iron_ = Eigen::Vector3d::Zero();
  uint64_t saturated_ = 0;
};

}  // namespace magstride::sim
