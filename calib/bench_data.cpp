#include "calib/bench_data.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/Geometry>

#include "host/recording/recording.h"

namespace magstride::calib {

Eigen::Matrix3d rig_rotation(const BenchPoint& p) {
  double a = p.rotvec_rad.norm();
  // From ~1e154 rad the squares overflow and the angle came out infinite, the
  // matrix NaN (a fuzzer's find); the scaled norm is the same angle.
  if (!std::isfinite(a)) a = p.rotvec_rad.stableNorm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, p.rotvec_rad / a).toRotationMatrix();
}

bool read_bench_csv(const std::string& path, const BenchReadOptions& opt, BenchSession& out,
                    std::string& error) {
  out = BenchSession();
  out.path = path;
  rec::CsvTable t;
  if (!rec::read_csv(path, t, error)) return false;
  const char* required[] = {"x_m", "y_m", "z_m", "bx_uT", "by_uT", "bz_uT"};
  int c[6];
  for (int i = 0; i < 6; ++i) {
    c[i] = t.col(required[i]);
    if (c[i] < 0) {
      error = path + ":1: missing column '" + required[i] +
              "' (need x_m,y_m,z_m,bx_uT,by_uT,bz_uT; see docs/calibration.md)";
      return false;
    }
  }
  const int rx = t.col("rx_rad"), ry = t.col("ry_rad"), rz = t.col("rz_rad");
  const int rot_cols = (rx >= 0) + (ry >= 0) + (rz >= 0);
  if (rot_cols != 0 && rot_cols != 3) {
    error = path + ":1: rotation needs all of rx_rad,ry_rad,rz_rad";
    return false;
  }
  out.has_rotation = rot_cols == 3;
  const int cs = t.col("samples");
  for (size_t r = 0; r < t.rows; ++r) {
    const size_t line = t.lines[r];
    BenchPoint p;
    p.line = line;
    for (int i = 0; i < 3; ++i) {
      p.pos_m(i) = t.at(r, c[i]);
      p.field_uT(i) = t.at(r, c[3 + i]);
    }
    if (out.has_rotation) p.rotvec_rad = Eigen::Vector3d(t.at(r, rx), t.at(r, ry), t.at(r, rz));
    if (cs >= 0) p.samples = t.at(r, cs);
    if (!p.pos_m.allFinite() || !p.field_uT.allFinite() || !p.rotvec_rad.allFinite() ||
        !std::isfinite(p.samples)) {
      error = path + ":" + std::to_string(line) + ": NaN in a measurement";
      return false;
    }
    if (!(p.samples >= 1.0)) {
      error = path + ":" + std::to_string(line) + ": samples must be >= 1";
      return false;
    }
    if (p.pos_m.norm() < opt.min_range_m) {
      error = path + ":" + std::to_string(line) + ": position " + std::to_string(p.pos_m.norm()) +
              " m from the magnet, closer than " + std::to_string(opt.min_range_m) + " m";
      return false;
    }
    if (p.field_uT.cwiseAbs().maxCoeff() >= opt.full_scale_uT) {
      ++out.saturated_rows;
      continue;
    }
    out.points.push_back(p);
  }
  // Duplicates: sort by position and compare neighbours.
  std::vector<size_t> idx(out.points.size());
  std::iota(idx.begin(), idx.end(), size_t(0));
  auto key = [&](size_t i) { return out.points[i].pos_m; };
  std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) {
    const Eigen::Vector3d pa = key(a), pb = key(b);
    return std::lexicographical_compare(pa.data(), pa.data() + 3, pb.data(), pb.data() + 3);
  });
  for (size_t k = 1; k < idx.size(); ++k) {
    // Lexicographic neighbours catch exact and near duplicates in x; scan a
    // short window for the rest (positions within 1 um).
    for (size_t j = k; j-- > 0 && out.points[idx[k]].pos_m.x() - out.points[idx[j]].pos_m.x() < 1e-6;) {
      const BenchPoint& a = out.points[idx[j]];
      const BenchPoint& b = out.points[idx[k]];
      if ((a.pos_m - b.pos_m).norm() < 1e-6 && (a.rotvec_rad - b.rotvec_rad).norm() < 1e-9) {
        error = path + ":" + std::to_string(std::max(a.line, b.line)) +
                ": duplicate point (same position and orientation as line " +
                std::to_string(std::min(a.line, b.line)) + ")";
        return false;
      }
    }
  }
  if (out.points.size() < opt.min_points) {
    error = path + ": " + std::to_string(out.points.size()) + " usable points (" +
            std::to_string(out.saturated_rows) + " saturated), need at least " +
            std::to_string(opt.min_points);
    return false;
  }
  return true;
}

bool write_bench_csv(const std::string& path, const BenchSession& s, std::string& error,
                     const std::vector<Eigen::Vector3d>* truth) {
  rec::CsvWriter w;
  std::vector<std::string> names = {"x_m", "y_m", "z_m", "bx_uT", "by_uT", "bz_uT"};
  std::vector<int> dec = {6, 6, 6, 4, 4, 4};
  if (s.has_rotation) {
    names.insert(names.end(), {"rx_rad", "ry_rad", "rz_rad"});
    dec.insert(dec.end(), {6, 6, 6});
  }
  names.push_back("samples");
  dec.push_back(0);
  if (truth) {
    names.insert(names.end(), {"true_bx_uT", "true_by_uT", "true_bz_uT"});
    dec.insert(dec.end(), {4, 4, 4});
  }
  if (!w.open(path, names, dec, error)) return false;
  std::vector<double> row(names.size());
  for (const BenchPoint& p : s.points) {
    size_t k = 0;
    for (int i = 0; i < 3; ++i) row[k++] = p.pos_m(i);
    for (int i = 0; i < 3; ++i) row[k++] = p.field_uT(i);
    if (s.has_rotation)
      for (int i = 0; i < 3; ++i) row[k++] = p.rotvec_rad(i);
    row[k++] = p.samples;
    if (truth)
      for (int i = 0; i < 3; ++i) row[k++] = (*truth)[static_cast<size_t>(&p - s.points.data())](i);
    w.row(row.data());
  }
  return w.close(error);
}

}  // namespace magstride::calib

namespace magstride::calib {

bool read_bench_truth(const std::string& path, const BenchSession& s, std::vector<Eigen::Vector3d>& truth,
                      std::string& error) {
  truth.clear();
  rec::CsvTable t;
  if (!rec::read_csv(path, t, error)) return false;
  const int c0 = t.col("true_bx_uT"), c1 = t.col("true_by_uT"), c2 = t.col("true_bz_uT");
  if (c0 < 0 || c1 < 0 || c2 < 0) {
    error = path + ": no truth columns";
    return false;
  }
  // Rows by line number (the session kept the unsaturated ones).
  size_t r = 0;
  for (const BenchPoint& p : s.points) {
    while (r < t.rows && t.lines[r] != p.line) ++r;
    if (r == t.rows) {
      error = path + ": truth rows do not match the session";
      return false;
    }
    truth.emplace_back(t.at(r, c0), t.at(r, c1), t.at(r, c2));
  }
  return true;
}

}  // namespace magstride::calib
