// Bench measurements of the magnet's field (docs/calibration.md, "Bench CSV").
//
// Columns (header line first, as every magstride CSV):
//   x_m,y_m,z_m        the magnetometer's position relative to the magnet's
//                      nominal centre, in the magnet's frame (the rig's frame)
//   bx_uT,by_uT,bz_uT  the field the magnetometer read, in its own frame, raw:
//                      Earth's field and its offset included
//   rx_rad,ry_rad,rz_rad  optional: rotation vector of R_sensor_from_magnet
//                      where the rig turns the magnet (absent: frames aligned)
//   samples            optional: readings averaged into this row (default 1)
// Readings at the magnetometer's full scale are saturated: they are excluded
// and counted, never fitted.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace magstride::calib {

struct BenchPoint {
  Eigen::Vector3d pos_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d field_uT = Eigen::Vector3d::Zero();
  Eigen::Vector3d rotvec_rad = Eigen::Vector3d::Zero();  // sensor_from_magnet
  double samples = 1.0;
  size_t line = 0;  // in the source file
};

// R_sensor_from_magnet of a row (identity where the rig keeps the frames aligned).
Eigen::Matrix3d rig_rotation(const BenchPoint& p);

struct BenchSession {
  std::string path;
  bool has_rotation = false;
  std::vector<BenchPoint> points;
  size_t saturated_rows = 0;  // excluded
};

struct BenchReadOptions {
  double full_scale_uT = 1600.0;  // LIS3MDL at +/-16 gauss
  double min_range_m = 0.02;      // closer than this the rig would touch the magnet
  size_t min_points = 20;         // fewer cannot constrain a dipole with an offset
};

// Strict: a malformed line, a NaN, a point closer than min_range_m, two rows at
// the same position (within 1 um) with the same orientation, or too few
// usable points is an error naming the line(s). Returns false with `error`.
bool read_bench_csv(const std::string& path, const BenchReadOptions& opt, BenchSession& out,
                    std::string& error);

// Atomic (PATH.partial, renamed on success). `truth` (the simulator's
// noiseless readings, one per point) adds columns true_bx_uT,true_by_uT,true_bz_uT.
bool write_bench_csv(const std::string& path, const BenchSession& s, std::string& error,
                     const std::vector<Eigen::Vector3d>* truth = nullptr);

// The truth columns of a simulated session, in the order of s.points (rows
// excluded as saturated are skipped the same way). False if absent.
bool read_bench_truth(const std::string& path, const BenchSession& s, std::vector<Eigen::Vector3d>& truth,
                      std::string& error);

}  // namespace magstride::calib
