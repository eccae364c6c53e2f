// From a fitted model and the bench points to the firmware's FieldCalibration:
// the model's dipoles, plus (optionally) the residual the dipoles leave at the
// bench points, triangulated (CGAL, r^3-scaled) and resampled at the nodes of
// the blob's spherical grid. Nodes outside the bench points' hull get zero
// residual: there the dipoles are all the bench measured.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "calib/bench_data.h"
#include "calib/magnet_model.h"
#include "common/field/calibration_blob.h"

namespace magstride::calib {

struct GridSpec {
  bool enabled = true;
  int n_r = 12, n_theta = 19, n_phi = 20;  // 4,560 nodes: 25% radial, 10 deg, 18 deg steps
  double r_min_m = 0.05, r_max_m = 0.60;
};

struct ExportStats {
  size_t nodes = 0, nodes_outside_hull = 0;
  double max_residual_uT_m3 = 0.0;
};

// The magnet-frame field each bench point measured, under the model's offset,
// soft iron and the rig's rotation.
std::vector<Eigen::Vector3d> magnet_frame_fields(const std::vector<BenchPoint>& pts, const MagnetModel& model);

// Returns false with `error` (capacity, a degenerate triangulation).
bool make_calibration(const std::vector<BenchPoint>& pts, const MagnetModel& model, const GridSpec& grid,
                      uint32_t calibration_id, FieldCalibration& out, ExportStats& stats, std::string& error);

// Encodes and writes atomically (PATH.partial, then rename): never a partial
// blob under the final name.
bool write_blob(const std::string& path, const FieldCalibration& cal, size_t& bytes, std::string& error);
bool read_blob(const std::string& path, FieldCalibration& out, std::string& error);

}  // namespace magstride::calib
