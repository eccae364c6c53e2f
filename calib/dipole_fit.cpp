#include "calib/dipole_fit.h"

#include <cmath>
#include <memory>

#include <Eigen/Geometry>
#include <ceres/ceres.h>

namespace magstride::calib {

namespace {

// One bench point: parameter blocks are the N dipoles (6 each), the offset (3)
// and the soft iron (5).
struct PointResidual {
  PointResidual(const BenchPoint& p, int n, double sigma) : R(rig_rotation(p)), pos(p.pos_m), b(p.field_uT), n_dipoles(n), inv_sigma(1.0 / sigma) {}
  template <typename S>
  bool operator()(S const* const* params, S* residual) const {
    Eigen::Matrix<S, 3, 1> bm = Eigen::Matrix<S, 3, 1>::Zero();
    for (int k = 0; k < n_dipoles; ++k) bm += dipole_field_uT(params[k], params[k] + 3, pos);
    const S* h = params[n_dipoles];
    const Eigen::Matrix<S, 3, 3> A = soft_iron_from(params[n_dipoles + 1]);
    const Eigen::Matrix<S, 3, 1> pred = A * (R.cast<S>() * bm);
    for (int i = 0; i < 3; ++i) residual[i] = (pred(i) + h[i] - S(b(i))) * S(inv_sigma);
    return true;
  }
  Eigen::Matrix3d R;
  Eigen::Vector3d pos, b;
  int n_dipoles;
  double inv_sigma;
};

}  // namespace

double point_sigma_uT(const BenchPoint& p, const MagnetModel& model, const FitOptions& opt) {
  const double B = model.magnet_field_uT(p.pos_m).norm();
  const double grad = 3.0 * B / p.pos_m.norm();
  const double noise = opt.sigma_noise_uT / std::sqrt(p.samples);
  return std::sqrt(noise * noise + (opt.sigma_pos_m * grad) * (opt.sigma_pos_m * grad));
}

MagnetModel initial_point_dipole(const std::vector<BenchPoint>& pts) {
  // b = R K(p) m + h, K the dipole kernel: 6 unknowns, normal equations.
  Eigen::Matrix<double, 6, 6> N = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
  const double zero[3] = {0, 0, 0};
  for (const BenchPoint& p : pts) {
    Eigen::Matrix<double, 3, 6> J;
    const Eigen::Matrix3d R = rig_rotation(p);
    for (int j = 0; j < 3; ++j) {
      double e[3] = {0, 0, 0};
      e[j] = 1.0;
      J.col(j) = R * dipole_field_uT(e, zero, p.pos_m);
    }
    J.rightCols<3>().setIdentity();
    // Equal weight per relative error: near points would swamp the rest.
    const double w = 1.0 / std::max(1e-3, p.field_uT.squaredNorm());
    N += w * J.transpose() * J;
    rhs += w * J.transpose() * p.field_uT;
  }
  const Eigen::Matrix<double, 6, 1> x = N.ldlt().solve(rhs);
  MagnetModel m;
  m.dipoles.push_back({x.head<3>(), Eigen::Vector3d::Zero()});
  m.offset_uT = x.tail<3>();
  return m;
}

FitResult fit_magnet(const std::vector<BenchPoint>& pts, const FitOptions& opt) {
  FitResult res;
  const int n = opt.dipoles;
  if (n < 1 || n > 8) {
    res.message = "dipole count must be 1..8";
    return res;
  }
  const int n_params = 6 * n + 3 + (opt.soft_iron ? 5 : 0);
  if (static_cast<int>(pts.size()) * 3 < 2 * n_params) {
    res.message = "too few points for " + std::to_string(n_params) + " parameters";
    return res;
  }
  MagnetModel init = initial_point_dipole(pts);
  if (!init.dipoles[0].moment_Am2.allFinite() || init.dipoles[0].moment_Am2.norm() == 0.0) {
    res.message = "degenerate geometry: the linear dipole fit has no solution";
    return res;
  }
  // N dipoles sharing the moment, spread 3 mm around the centre: along the
  // axis for two, on a ring perpendicular to it for more (a flat magnet's
  // octupole is of the oblate sign, which only a ring can carry).
  MagnetModel model = init;
  model.dipoles.clear();
  const Eigen::Vector3d m0 = init.dipoles[0].moment_Am2;
  const Eigen::Vector3d axis = m0.normalized();
  const Eigen::Vector3d u = axis.unitOrthogonal(), v = axis.cross(u);
  for (int k = 0; k < n; ++k) {
    Dipole d;
    d.moment_Am2 = m0 / n;
    if (n == 2) {
      d.centre_m = (k == 0 ? 3e-3 : -3e-3) * axis;
    } else if (n > 2) {
      const double a = 2.0 * M_PI * k / n;
      d.centre_m = 3e-3 * (std::cos(a) * u + std::sin(a) * v);
    }
    model.dipoles.push_back(d);
  }

  std::vector<std::vector<double>> blocks(static_cast<size_t>(n) + 2);
  for (int k = 0; k < n; ++k) {
    const Dipole& d = model.dipoles[static_cast<size_t>(k)];
    blocks[static_cast<size_t>(k)] = {d.moment_Am2.x(), d.moment_Am2.y(), d.moment_Am2.z(),
                                      d.centre_m.x(), d.centre_m.y(), d.centre_m.z()};
  }
  blocks[static_cast<size_t>(n)] = {model.offset_uT.x(), model.offset_uT.y(), model.offset_uT.z()};
  blocks[static_cast<size_t>(n) + 1] = {0, 0, 0, 0, 0};

  ceres::Problem problem;
  for (const BenchPoint& p : pts) {
    auto* f = new PointResidual(p, n, point_sigma_uT(p, init, opt));
    auto* cost = new ceres::DynamicAutoDiffCostFunction<PointResidual, 8>(f);
    for (int k = 0; k < n; ++k) cost->AddParameterBlock(6);
    cost->AddParameterBlock(3);
    cost->AddParameterBlock(5);
    cost->SetNumResiduals(3);
    std::vector<double*> ptrs;
    for (auto& b : blocks) ptrs.push_back(b.data());
    problem.AddResidualBlock(cost, new ceres::HuberLoss(opt.huber_sigmas), ptrs);
  }
  if (!opt.soft_iron) problem.SetParameterBlockConstant(blocks.back().data());

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;  // 26 parameters at most: the normal equations are tiny
  so.max_num_iterations = opt.max_iterations;
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  so.logging_type = ceres::SILENT;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  res.iterations = static_cast<int>(summary.iterations.size());
  if (!summary.IsSolutionUsable()) {
    res.message = "Ceres: " + summary.message;
    return res;
  }

  for (int k = 0; k < n; ++k) {
    const auto& b = blocks[static_cast<size_t>(k)];
    model.dipoles[static_cast<size_t>(k)] = {Eigen::Vector3d(b[0], b[1], b[2]), Eigen::Vector3d(b[3], b[4], b[5])};
  }
  const auto& h = blocks[static_cast<size_t>(n)];
  model.offset_uT = Eigen::Vector3d(h[0], h[1], h[2]);
  for (int i = 0; i < 5; ++i) model.soft_iron[i] = blocks.back()[static_cast<size_t>(i)];
  res.model = model;

  double ss = 0.0, chi2 = 0.0;
  for (const BenchPoint& p : pts) {
    const Eigen::Vector3d e = model.reading_uT(p.pos_m, rig_rotation(p)) - p.field_uT;
    ss += e.squaredNorm();
    const double s = point_sigma_uT(p, init, opt);
    chi2 += e.squaredNorm() / (s * s);
  }
  res.rms_uT = std::sqrt(ss / (3.0 * static_cast<double>(pts.size())));
  const int free_params = n_params;
  res.chi2_per_dof = chi2 / std::max(1.0, 3.0 * static_cast<double>(pts.size()) - free_params);
  res.ok = true;
  res.message = "converged (" + std::string(ceres::TerminationTypeToString(summary.termination_type)) + ")";

  for (int k = 0; k < n; ++k) {
    const std::string d = "dipole" + std::to_string(k) + ".";
    for (const char* s : {"mx_Am2", "my_Am2", "mz_Am2", "cx_m", "cy_m", "cz_m"}) res.parameter_names.push_back(d + s);
  }
  for (const char* s : {"offset_x_uT", "offset_y_uT", "offset_z_uT"}) res.parameter_names.push_back(s);
  if (opt.soft_iron)
    for (const char* s : {"soft_xx", "soft_yy", "soft_xy", "soft_xz", "soft_yz"}) res.parameter_names.push_back(s);

  if (opt.covariance) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    co.null_space_rank = -1;  // a sum of dipoles has near-degenerate directions
    co.min_reciprocal_condition_number = 1e-14;
    ceres::Covariance cov(co);
    std::vector<const double*> cblocks;
    for (size_t k = 0; k < blocks.size(); ++k) {
      if (!opt.soft_iron && k + 1 == blocks.size()) continue;
      cblocks.push_back(blocks[k].data());
    }
    if (cov.Compute(cblocks, &problem)) {
      std::vector<double> full(static_cast<size_t>(n_params * n_params));
      if (cov.GetCovarianceMatrix(cblocks, full.data())) {
        // Scale by the fit's chi2 when it exceeds 1: the sigma model is a prior.
        const double scale = std::max(1.0, res.chi2_per_dof);
        for (int i = 0; i < n_params; ++i)
          res.parameter_sigma.push_back(std::sqrt(std::max(0.0, full[static_cast<size_t>(i * n_params + i)] * scale)));
        res.covariance_ok = true;
      }
    }
  }
  return res;
}

}  // namespace magstride::calib
