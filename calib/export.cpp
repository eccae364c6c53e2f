#include "calib/export.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>

#include <Eigen/Geometry>

#include "calib/field_triangulation.h"
#include "common/field/tabulated_field.h"

namespace magstride::calib {

std::vector<Eigen::Vector3d> magnet_frame_fields(const std::vector<BenchPoint>& pts, const MagnetModel& model) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(pts.size());
  for (const BenchPoint& p : pts) {
    out.push_back(model.magnet_field_from_reading(p.field_uT, rig_rotation(p)));
  }
  return out;
}

bool make_calibration(const std::vector<BenchPoint>& pts, const MagnetModel& model, const GridSpec& grid,
                      uint32_t calibration_id, FieldCalibration& out, ExportStats& stats, std::string& error) {
  if (model.dipoles.size() > static_cast<size_t>(FieldCalibration::kMaxDipoles)) {
    error = "model has " + std::to_string(model.dipoles.size()) + " dipoles; the firmware holds " +
            std::to_string(FieldCalibration::kMaxDipoles);
    return false;
  }
  out = FieldCalibration();
  out.calibration_id = calibration_id;
  out.dipole_count = static_cast<int>(model.dipoles.size());
  for (size_t k = 0; k < model.dipoles.size(); ++k) {
    for (int i = 0; i < 3; ++i) {
      out.dipoles[k].moment_Am2[i] = static_cast<float>(model.dipoles[k].moment_Am2(i));
      out.dipoles[k].centre_m[i] = static_cast<float>(model.dipoles[k].centre_m(i));
    }
  }
  stats = ExportStats();
  if (!grid.enabled) return true;
  if (grid.n_r < 2 || grid.n_theta < 2 || grid.n_phi < 3 ||
      grid.n_r * grid.n_theta * grid.n_phi > FieldCalibration::kMaxGridNodes) {
    error = "grid " + std::to_string(grid.n_r) + "x" + std::to_string(grid.n_theta) + "x" +
            std::to_string(grid.n_phi) + " out of range (n_r>=2, n_theta>=2, n_phi>=3, at most " +
            std::to_string(FieldCalibration::kMaxGridNodes) + " nodes)";
    return false;
  }
  if (!(grid.r_min_m > 0.0 && grid.r_max_m > grid.r_min_m)) {
    error = "grid radii must satisfy 0 < r_min < r_max";
    return false;
  }
  // Residuals the dipoles leave, in the magnet frame, at the bench points.
  // The same float dipoles the firmware will evaluate.
  TabulatedField<double> dipoles_only(&out);
  const std::vector<Eigen::Vector3d> bm = magnet_frame_fields(pts, model);
  std::vector<Eigen::Vector3d> positions, residuals;
  for (size_t i = 0; i < pts.size(); ++i) {
    const FieldSample<double> s = dipoles_only.evaluate(pts[i].pos_m);
    if (!s.valid) continue;
    positions.push_back(pts[i].pos_m);
    residuals.push_back(bm[i] - s.field_uT);
  }
  FieldTriangulation tri;
  if (!tri.build(positions, residuals, true, error)) return false;

  out.n_r = grid.n_r;
  out.n_theta = grid.n_theta;
  out.n_phi = grid.n_phi;
  out.r_min_m = static_cast<float>(grid.r_min_m);
  out.r_max_m = static_cast<float>(grid.r_max_m);
  std::vector<Eigen::Vector3d> nodes;
  for (int ir = 0; ir < out.n_r; ++ir)
    for (int it = 0; it < out.n_theta; ++it)
      for (int ip = 0; ip < out.n_phi; ++ip)
        nodes.push_back(TabulatedField<double>::node_position(out, ir, it, ip));
  const auto zero = [](const Eigen::Vector3d&) { return Eigen::Vector3d::Zero().eval(); };
  const std::vector<FieldTriangulation::Result> r = tri.interpolate_batch(nodes, zero);
  stats.nodes = nodes.size();
  for (size_t n = 0; n < nodes.size(); ++n) {
    const Eigen::Vector3d s = r[n].inside ? Eigen::Vector3d(r[n].value * std::pow(nodes[n].norm(), 3)) : Eigen::Vector3d::Zero();
    if (!r[n].inside) ++stats.nodes_outside_hull;
    stats.max_residual_uT_m3 = std::max(stats.max_residual_uT_m3, s.norm());
    for (int i = 0; i < 3; ++i) out.grid_uT_m3[n][i] = static_cast<float>(s(i));
  }
  return true;
}

bool write_blob(const std::string& path, const FieldCalibration& cal, size_t& bytes, std::string& error) {
  std::vector<uint8_t> buf(FieldCalibration::kMaxBlobBytes);
  const BlobStatus st = encode_calibration(cal, buf.data(), buf.size(), &bytes);
  if (st != BlobStatus::kOk) {
    error = std::string("cannot encode: ") + blob_status_text(st);
    return false;
  }
  const std::string tmp = path + ".partial";
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) {
    error = tmp + ": cannot open (" + std::strerror(errno) + ")";
    return false;
  }
  const bool ok = std::fwrite(buf.data(), 1, bytes, f) == bytes && std::fflush(f) == 0;
  if (std::fclose(f) != 0 || !ok) {
    error = tmp + ": write failed (" + std::strerror(errno) + ")";
    std::remove(tmp.c_str());
    return false;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    error = path + ": cannot rename into place (" + std::strerror(errno) + ")";
    std::remove(tmp.c_str());
    return false;
  }
  return true;
}

bool read_blob(const std::string& path, FieldCalibration& out, std::string& error) {
  std::ifstream f(path, std::ios::binary);
  if (!f) {
    error = path + ": cannot open (" + std::strerror(errno) + ")";
    return false;
  }
  const std::vector<uint8_t> data((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  size_t at = 0;
  const BlobStatus st = decode_calibration(data.data(), data.size(), out, &at);
  if (st != BlobStatus::kOk) {
    error = path + ": byte " + std::to_string(at) + ": " + blob_status_text(st);
    return false;
  }
  return true;
}

}  // namespace magstride::calib
