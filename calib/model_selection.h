// k-fold cross-validation of the field models on bench points: every model is
// fitted on k-1 folds and predicts the readings of the held-out fold; errors
// are binned by distance from the magnet.
//
// Models: "dipoleN" (Ceres, N dipoles), "tri" (the document's barycentric
// interpolation of the measured field, dipole1 outside the hull), "tri_r3"
// (the same on |p|^3 B), and "blob" (what the firmware gets: the best
// dipoleN plus the resampled residual grid, evaluated in float by common/).
#pragma once

#include <string>
#include <vector>

#include "calib/bench_data.h"
#include "calib/dipole_fit.h"
#include "calib/export.h"

namespace magstride::calib {

struct SelectionOptions {
  int folds = 5;
  uint64_t seed = 1;
  std::vector<int> dipole_counts = {1, 2, 3};
  std::vector<double> band_edges_m = {0.05, 0.10, 0.20, 0.30, 0.40, 0.60};
  FitOptions fit;
  GridSpec grid;
  // Optional noiseless readings (the simulator writes them), for errors
  // against truth beside errors against held-out measurements.
  const std::vector<Eigen::Vector3d>* truth = nullptr;
};

struct BandStats {
  double lo_m = 0, hi_m = 0;
  size_t n = 0, outside_hull = 0;
  double rms_uT = 0, rms_rel_pct = 0;      // vs held-out measurements
  double truth_rms_rel_pct = -1;           // vs noiseless readings, when known
  double noise_floor_pct = 0;              // the measurement's own expected error
};

struct ModelScore {
  std::string model;
  std::vector<BandStats> bands;
  double rms_rel_pct_10_40 = 0, truth_rms_rel_pct_10_40 = -1;  // the done criterion's range
};

struct SelectionResult {
  std::vector<ModelScore> models;
  std::string best;  // lowest rms_rel_pct_10_40
  int best_dipoles = 1;
};

// Progress lines go to `progress` (may be null).
SelectionResult cross_validate(const std::vector<BenchPoint>& pts, const SelectionOptions& opt,
                               std::FILE* progress);

}  // namespace magstride::calib
