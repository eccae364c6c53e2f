// Ceres fits of the magnet model (calib/magnet_model.h) to bench points:
// a point dipole (N = 1: moment and centre offset) or a sum of N dipoles, with
// the sensor's offset and (optionally) traceless soft iron, under a Huber loss
// on residuals normalised by each point's expected error
//   sigma_i^2 = sigma_noise^2 / samples + (sigma_pos |dB/dr|)^2,  |dB/dr| ~ 3|B|/r
// (rig position error matters near the magnet, noise far from it).
#pragma once

#include <string>
#include <vector>

#include "calib/bench_data.h"
#include "calib/magnet_model.h"

namespace magstride::calib {

struct FitOptions {
  int dipoles = 1;
  bool soft_iron = true;
  double sigma_noise_uT = 0.61;  // per reading, vector norm / sqrt(3) per axis: LIS3MDL UHP
  double sigma_pos_m = 2e-4;     // rig positioning
  double huber_sigmas = 3.0;
  int max_iterations = 200;
  bool covariance = true;
};

struct FitResult {
  bool ok = false;
  std::string message;
  MagnetModel model;
  int iterations = 0;
  double rms_uT = 0.0;          // unweighted residual RMS (per axis)
  double chi2_per_dof = 0.0;    // with the sigma model above
  bool covariance_ok = false;
  // 1-sigma of each parameter, in the order of `parameter_names`.
  std::vector<std::string> parameter_names;
  std::vector<double> parameter_sigma;
};

// Per-point expected error (per axis) under a model.
double point_sigma_uT(const BenchPoint& p, const MagnetModel& model, const FitOptions& opt);

// Linear least squares for one dipole's moment and the offset, centre at the
// origin: the starting point of every fit (the field is linear in both).
MagnetModel initial_point_dipole(const std::vector<BenchPoint>& pts);

FitResult fit_magnet(const std::vector<BenchPoint>& pts, const FitOptions& opt);

}  // namespace magstride::calib
