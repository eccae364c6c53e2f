#include "calib/model_selection.h"

#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <random>

#include <Eigen/Geometry>

#include "calib/field_triangulation.h"
#include "common/field/tabulated_field.h"

namespace magstride::calib {

namespace {

struct Accum {
  size_t n = 0, outside = 0, n_truth = 0;
  double se = 0, rel2 = 0, truth_rel2 = 0, floor2 = 0;
};

}  // namespace

SelectionResult cross_validate(const std::vector<BenchPoint>& pts, const SelectionOptions& opt,
                               std::FILE* progress) {
  const size_t n = pts.size();
  std::vector<int> fold(n);
  std::mt19937_64 rng(opt.seed);
  for (size_t i = 0; i < n; ++i) fold[i] = static_cast<int>(i % static_cast<size_t>(opt.folds));
  std::shuffle(fold.begin(), fold.end(), rng);

  std::vector<std::string> names;
  for (int d : opt.dipole_counts) names.push_back("dipole" + std::to_string(d));
  names.insert(names.end(), {"tri", "tri_r3", "blob"});
  const size_t nb = opt.band_edges_m.size() - 1;
  std::map<std::string, std::vector<Accum>> acc;
  std::map<std::string, Accum> acc_10_40;
  for (const auto& m : names) acc[m].resize(nb);

  auto band_of = [&](double r) -> int {
    for (size_t b = 0; b < nb; ++b)
      if (r >= opt.band_edges_m[b] && r < opt.band_edges_m[b + 1]) return static_cast<int>(b);
    return -1;
  };
  auto record = [&](const std::string& m, size_t i, const Eigen::Vector3d& pred, bool outside,
                    const MagnetModel& ref) {
    const BenchPoint& p = pts[i];
    const double r = p.pos_m.norm();
    const int b = band_of(r);
    const Eigen::Vector3d e = pred - p.field_uT;
    const double B = (p.field_uT - ref.offset_uT).norm();  // the magnet's share of the reading
    const double s = point_sigma_uT(p, ref, opt.fit);
    for (int which = 0; which < 2; ++which) {
      if (which == 0 && b < 0) continue;
      if (which == 1 && !(r >= 0.10 && r <= 0.40)) continue;
      Accum& a = which == 0 ? acc[m][static_cast<size_t>(b)] : acc_10_40[m];
      ++a.n;
      a.outside += outside;
      a.se += e.squaredNorm();
      a.rel2 += e.squaredNorm() / (B * B);
      a.floor2 += 3.0 * s * s / (B * B);
      if (opt.truth) {
        const Eigen::Vector3d et = pred - (*opt.truth)[i];
        a.truth_rel2 += et.squaredNorm() / (B * B);
        ++a.n_truth;
      }
    }
  };

  int best_d = opt.dipole_counts.front();
  for (int k = 0; k < opt.folds; ++k) {
    std::vector<BenchPoint> train;
    std::vector<size_t> test;
    for (size_t i = 0; i < n; ++i) {
      if (fold[i] == k) test.push_back(i);
      else train.push_back(pts[i]);
    }
    std::map<int, MagnetModel> fitted;
    double best_rms = 1e300;
    for (int d : opt.dipole_counts) {
      FitOptions fo = opt.fit;
      fo.dipoles = d;
      fo.covariance = false;
      const FitResult fr = fit_magnet(train, fo);
      if (!fr.ok) continue;
      fitted[d] = fr.model;
      for (size_t i : test) record("dipole" + std::to_string(d), i, fr.model.reading_uT(pts[i].pos_m, rig_rotation(pts[i])), false, fr.model);
      if (fr.rms_uT < best_rms) {
        best_rms = fr.rms_uT;
        if (k == 0) best_d = d;
      }
    }
    if (fitted.empty()) continue;
    const MagnetModel& base = fitted.begin()->second;  // the point dipole: offset, soft iron, fallback
    const std::vector<Eigen::Vector3d> bm = magnet_frame_fields(train, base);
    std::vector<Eigen::Vector3d> pos;
    for (const BenchPoint& p : train) pos.push_back(p.pos_m);
    for (int scaled = 0; scaled < 2; ++scaled) {
      FieldTriangulation tri;
      std::string err;
      if (!tri.build(pos, bm, scaled == 1, err)) continue;
      std::vector<Eigen::Vector3d> q;
      for (size_t i : test) q.push_back(pts[i].pos_m);
      const auto fallback = [&](const Eigen::Vector3d& x) { return base.magnet_field_uT(x); };
      const auto res = tri.interpolate_batch(q, fallback);
      for (size_t j = 0; j < test.size(); ++j) {
        const size_t i = test[j];
        const Eigen::Vector3d pred = base.A() * (rig_rotation(pts[i]) * res[j].value) + base.offset_uT;
        record(scaled ? "tri_r3" : "tri", i, pred, !res[j].inside, base);
      }
    }
    // The blob: best dipole count of the first fold (fixed thereafter so that
    // every fold scores the same model).
    if (fitted.count(best_d)) {
      const MagnetModel& bmod = fitted[best_d];
      auto cal = std::make_unique<FieldCalibration>();
      ExportStats st;
      std::string err;
      if (make_calibration(train, bmod, opt.grid, 0, *cal, st, err)) {
        TabulatedField<float> field(cal.get());
        for (size_t i : test) {
          const FieldSample<float> s = field.evaluate(pts[i].pos_m.cast<float>());
          const Eigen::Vector3d bfield = s.valid ? s.field_uT.cast<double>() : bmod.magnet_field_uT(pts[i].pos_m);
          record("blob", i, bmod.A() * (rig_rotation(pts[i]) * bfield) + bmod.offset_uT, !s.tabulated, bmod);
        }
      }
    }
    if (progress) std::fprintf(progress, "cross-validation: fold %d/%d done\n", k + 1, opt.folds);
  }

  SelectionResult out;
  out.best_dipoles = best_d;
  double best = 1e300;
  for (const auto& m : names) {
    ModelScore ms;
    ms.model = m;
    for (size_t b = 0; b < nb; ++b) {
      const Accum& a = acc[m][b];
      BandStats bs;
      bs.lo_m = opt.band_edges_m[b];
      bs.hi_m = opt.band_edges_m[b + 1];
      bs.n = a.n;
      bs.outside_hull = a.outside;
      if (a.n) {
        bs.rms_uT = std::sqrt(a.se / (3.0 * double(a.n)));
        bs.rms_rel_pct = 100.0 * std::sqrt(a.rel2 / double(a.n));
        bs.noise_floor_pct = 100.0 * std::sqrt(a.floor2 / double(a.n));
        if (a.n_truth) bs.truth_rms_rel_pct = 100.0 * std::sqrt(a.truth_rel2 / double(a.n_truth));
      }
      ms.bands.push_back(bs);
    }
    const Accum& a = acc_10_40[m];
    if (a.n == 0) continue;
    ms.rms_rel_pct_10_40 = 100.0 * std::sqrt(a.rel2 / double(a.n));
    if (a.n_truth) ms.truth_rms_rel_pct_10_40 = 100.0 * std::sqrt(a.truth_rel2 / double(a.n_truth));
    if (ms.rms_rel_pct_10_40 < best) {
      best = ms.rms_rel_pct_10_40;
      out.best = m;
    }
    out.models.push_back(ms);
  }
  return out;
}

}  // namespace magstride::calib
