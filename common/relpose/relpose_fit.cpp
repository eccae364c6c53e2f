#include "common/relpose/relpose_fit.h"

#include <cmath>

#include "common/relpose/damped_least_squares.h"
#include "common/relpose/relpose_ambient.h"

namespace magstride {

template <typename T>
void SegmentBuffer<T>::push(const RelPoseSample<T>& s) {
  // Keep every stride_-th sample; when full, thin to every other and double
  // the stride (bounded memory, whole segment covered).
  if (phase_++ % stride_ != 0) return;
  if (count_ == kCapacity) {
    for (int i = 0; i < kCapacity / 2; ++i) samples_[i] = samples_[2 * i];
    count_ = kCapacity / 2;
    stride_ *= 2;
    phase_ = 1;
  }
  samples_[count_++] = s;
}

template <typename T>
bool RelPoseFit<T>::predict(const RelPoseSample<T>& s, const Vec3<T>& pivot, const Vec3<T>& T_c,
                            const Mat3<T>& C_c, Vec3<T>& b_uT, Eigen::Matrix<T, 3, 6>* J) const {
  return predict_with_track(s, pivot, T_c, C_c, C_c, true, b_uT, J);
}

// common/eigen.h's series where it holds (every correction and search start
// is far inside 0.8 rad), libm beyond, as quat_from_rotvec: the same bits on
// the MCU, the posix build and the evaluation.
template <typename T>
Mat3<T> RelPoseFit<T>::heading_turn(T heading_rad) {
  T c, sn;
  if (std::fabs(heading_rad) <= T(0.8)) {
    sin_cos_series(heading_rad, sn, c);
  } else {
    c = std::cos(heading_rad);
    sn = std::sin(heading_rad);
  }
  Mat3<T> Rz;
  Rz << c, -sn, T(0), sn, c, T(0), T(0), T(0), T(1);
  return Rz;
}

template <typename T>
bool RelPoseFit<T>::predict_turned(const RelPoseSample<T>& s, const Vec3<T>& pivot, const Vec3<T>& T_c,
                                   const Mat3<T>& C_c, const Mat3<T>& Rz, Vec3<T>& b_uT,
                                   Eigen::Matrix<T, 3, 6>* J) const {
  return predict_with_track(s, pivot, T_c, C_c, Rz, false, b_uT, J);
}

// The magnet's prediction and its Jacobian for one sample. With the track
// turned by C_track about p_0 (C_track = C_c, rigid; or Rz(psi), psi
// following C_c's z increment) and the attitude by C_c:
//   p = p_0 + C_track (p_i - p_0) + T_c,  Q = C_c R_m,  u = s - p,
//   b = R_s' Q B(Q' u).
// Left increments C_c <- exp([dth x]) C_c, T_c <- T_c + dT; with
// A = R_s' Q J Q' (J = dB/dv at v = Q' u) and a = C_track (p_i - p_0):
//   db/dT  = -A
//   db/dth = -R_s' [(Q B) x] + A [(u + a) x]                (rigid)
//   db/dth = -R_s' [(Q B) x] + A [u x] + (A [a x] e_z) e_z'  (track about the vertical)
// ([a x] e_z = (a_y, -a_x, 0)). Derivation in docs/relpose-fit.md;
// tests/unit/relpose_test.cpp checks both against central differences.
template <typename T>
bool RelPoseFit<T>::predict_with_track(const RelPoseSample<T>& s, const Vec3<T>& pivot, const Vec3<T>& T_c,
                                       const Mat3<T>& C_c, const Mat3<T>& C_track, bool rigid, Vec3<T>& b_uT,
                                       Eigen::Matrix<T, 3, 6>* J) const {
  const Vec3<T> arm = C_track * (s.magnet_pos_n_m - pivot);
  const Vec3<T> p = pivot + arm + T_c;
  const Mat3<T> Q = C_c * s.C_nav_from_magnet;
  const Vec3<T> u = s.sensor_pos_n_m - p;
  const FieldSample<T> f = magnet_.evaluate(Q.transpose() * u);
  if (!f.valid) return false;
  const Vec3<T> QB = Q * f.field_uT;
  const Mat3<T> Rst = s.C_nav_from_sensor.transpose();
  b_uT = Rst * QB;
  if (J) {
    const Mat3<T> A = Rst * Q * f.d_field_d_pos * Q.transpose();
    J->template block<3, 3>(0, 0) = -A;
    if (rigid) {
      J->template block<3, 3>(0, 3) = -Rst * skew(QB) + A * skew(Vec3<T>(u + arm));
    } else {
      J->template block<3, 3>(0, 3) = -Rst * skew(QB) + A * skew(u);
      J->col(5) += A * Vec3<T>(arm.y(), -arm.x(), T(0));
    }
  }
  return true;
}

namespace {

template <typename T>
using Jac = Eigen::Matrix<T, 3, 6>;
template <typename T>
using Vec6 = Eigen::Matrix<T, 6, 1>;

// The fit's unknowns: T_c and C_c.
template <typename T>
struct PoseCorrection {
  Vec3<T> T_c_m;
  Mat3<T> C_c;
};

// The samples that enter the fit, chosen once at the starting pose, and each
// one's information relative to 1/noise^2: the model error grows with the
// field (point dipole against the finite magnet, the tracks' own error).
template <typename T>
struct SampleSelection {
  bool use[SegmentBuffer<T>::kCapacity];
  T info[SegmentBuffer<T>::kCapacity];
  int used = 0;
};

// Saturated and non-finite readings out, and the magnet must be seen: its
// predicted field must vary across the segment by more than min_signal (a
// constant field is eaten by the ambient). False when it is not.
template <typename T>
bool select_samples(const RelPoseFit<T>& fit, const SegmentBuffer<T>& seg, const PoseCorrection<T>& start,
                    SampleSelection<T>& sel) {
  const RelPoseFitConfig<T>& cfg = fit.config();
  const Vec3<T> pivot = seg[0].magnet_pos_n_m;
  Vec3<T> b_lo = Vec3<T>::Constant(T(1e30)), b_hi = Vec3<T>::Constant(T(-1e30));
  sel.used = 0;
  for (int i = 0; i < seg.size(); ++i) {
    Vec3<T> b;
    sel.use[i] = seg[i].field_uT.allFinite() && seg[i].field_uT.cwiseAbs().maxCoeff() < cfg.saturation_uT &&
                 fit.predict(seg[i], pivot, start.T_c_m, start.C_c, b, nullptr);
    sel.info[i] = T(1);
    if (sel.use[i]) {
      const T rel = cfg.model_rel_error * b.norm() / cfg.noise_uT;
      sel.info[i] = T(1) / (T(1) + rel * rel);
      b_lo = b_lo.cwiseMin(b);
      b_hi = b_hi.cwiseMax(b);
      ++sel.used;
    }
  }
  return sel.used >= cfg.min_samples && !((b_hi - b_lo).maxCoeff() < cfg.min_signal_uT);
}

enum class Evaluation : uint8_t { kOk, kPredictionFailed, kAmbientSingular };

// The segment's cost for the solver: each selected sample's residual against
// the magnet's prediction, Huber-weighted (iteratively reweighted at every
// accepted step), the ambient eliminated by one of the models of
// relpose_ambient.h, and a weak prior on the rotation.
template <typename T, typename Ambient>
class SegmentCost {
 public:
  using Scalar = T;
  using State = PoseCorrection<T>;
  using System = ReducedSystem<T>;
  static constexpr int kNumParameters = 6;  // [T_c; rotation]

  SegmentCost(const RelPoseFit<T>& fit, const SegmentBuffer<T>& seg, const SampleSelection<T>& sel,
              const Ambient& ambient)
      : fit_(fit), cfg_(fit.config()), seg_(seg), sel_(sel), ambient_(ambient), pivot_(seg[0].magnet_pos_n_m),
        inv_var_(T(1) / (cfg_.noise_uT * cfg_.noise_uT)),
        prior_w_(T(1) / (cfg_.prior_rot_rad * cfg_.prior_rot_rad)) {
    for (int i = 0; i < seg.size(); ++i) weight_[i] = T(1);
  }

  // The first linearisation (a turning ambient's twice: again about the
  // ambient just found), and the robust weights from it.
  Evaluation start(const State& x, System& sys) {
    Evaluation e = evaluate(x, sys);
    if (e == Evaluation::kOk && Ambient::kRecentres) {
      ambient_.recentre(sys);
      e = evaluate(x, sys);
    }
    if (e == Evaluation::kOk) refresh_weights(sys);
    return e;
  }
  bool linearize(const State& x, System& sys) { return evaluate(x, sys) == Evaluation::kOk; }
  State plus(const State& x, const Vec6<T>& dx) const {
    State y;
    y.T_c_m = x.T_c_m + dx.template segment<3>(0);
    y.C_c = quat_from_rotvec(Vec3<T>(dx.template segment<3>(3))).toRotationMatrix() * x.C_c;
    return y;
  }
  // The trial already linearised at x (under the old weights). The next
  // trial must be judged by the cost the new weights give: judged by the
  // old weights' cost, half the fits stopped short of the optimum (up to
  // 9 mm and 40 mrad from Ceres', relpose_ceres_test).
  void reweight(const State& x, System& sys) {
    refresh_weights(sys);
    ambient_.recentre(sys);
    System relinearised;
    if (linearize(x, relinearised)) sys = relinearised;
  }
  T weight_sum() const {
    T wsum = T(0);
    for (int i = 0; i < seg_.size(); ++i) wsum += sel_.use[i] ? weight_[i] * sel_.info[i] : T(0);
    return wsum;
  }

 private:
  Evaluation evaluate(const State& x, System& sys);
  bool residual(int i, const State& x, const Mat3<T>& Rz, Vec3<T>& r, Jac<T>& J) const;
  void refresh_weights(const System& sys);

  const RelPoseFit<T>& fit_;
  const RelPoseFitConfig<T>& cfg_;
  const SegmentBuffer<T>& seg_;
  const SampleSelection<T>& sel_;
  Ambient ambient_;
  Vec3<T> pivot_;
  T inv_var_, prior_w_;
  T weight_[SegmentBuffer<T>::kCapacity];  // Huber
  Vec3<T> res_[SegmentBuffer<T>::kCapacity];  // of the last evaluate(), for the weights
};

// One pass: every selected sample into the ambient model, its reduced
// system, the prior. The prior is on C_c's rotation vector (as Ceres'
// angle-axis has it), and so is the track's heading: C_c's z. Their
// Jacobians are taken as the increments' (exact at C_c = I and close by: the
// cost each trial step is judged by is exact).
template <typename T, typename Ambient>
Evaluation SegmentCost<T, Ambient>::evaluate(const State& x, System& sys) {
  const Vec3<T> rv = rotvec_from_quat(Quat<T>(x.C_c).normalized());
  const Mat3<T> Rz = RelPoseFit<T>::heading_turn(cfg_.track_turns_about_vertical ? rv.z() : T(0));
  ambient_.begin();
  for (int i = 0; i < seg_.size(); ++i) {
    if (!sel_.use[i]) continue;
    Vec3<T> r;
    Jac<T> J;
    if (!residual(i, x, Rz, r, J)) return Evaluation::kPredictionFailed;
    res_[i] = r;
    ambient_.add(seg_[i], weight_[i] * sel_.info[i], r, J);
  }
  if (!ambient_.reduce(inv_var_, sys)) return Evaluation::kAmbientSingular;
  sys.cost += prior_w_ * rv.squaredNorm();
  for (int j = 3; j < 6; ++j) sys.H(j, j) += prior_w_;
  sys.g.template tail<3>() -= prior_w_ * rv;
  return Evaluation::kOk;
}

// r = y - b, J = db/dx. Variant B: the magnitude of what the magnet does
// not explain must be the (segment's constant) geomagnetic magnitude; one
// scalar residual in row 0, |r|, its constant eliminated like variant A's
// vector, and row 0 of J the prediction-side derivative -d|r|/dx = (r/|r|)' J.
template <typename T, typename Ambient>
bool SegmentCost<T, Ambient>::residual(int i, const State& x, const Mat3<T>& Rz, Vec3<T>& r, Jac<T>& J) const {
  Vec3<T> b;
  const bool ok = cfg_.track_turns_about_vertical ? fit_.predict_turned(seg_[i], pivot_, x.T_c_m, x.C_c, Rz, b, &J)
                                                  : fit_.predict(seg_[i], pivot_, x.T_c_m, x.C_c, b, &J);
  if (!ok) return false;
  r = seg_[i].field_uT - b;
  if (cfg_.variant == FitVariant::kGeomagneticResidual) {
    const T e = r.norm();
    if (!(e > T(1e-6))) return false;
    const Eigen::Matrix<T, 1, 6> row = (r / e).transpose() * J;
    J.setZero();
    J.row(0) = row;
    r = Vec3<T>(e, T(0), T(0));
  }
  return true;
}

// Huber weights at huber_k sigmas, from the residuals about the ambient found.
template <typename T, typename Ambient>
void SegmentCost<T, Ambient>::refresh_weights(const System& sys) {
  const T k = cfg_.huber_k;
  for (int i = 0; i < seg_.size(); ++i) {
    if (!sel_.use[i]) continue;
    const Vec3<T> c = ambient_.at(seg_[i], sys);
    const T e = (res_[i] - c).norm() * std::sqrt(sel_.info[i]) / cfg_.noise_uT;
    weight_[i] = e <= k ? T(1) : k / e;
  }
}

// The solution's report: weighted rms residual in units of each sample's
// sigma (1 when the model explains the readings to their noise) and in uT
// at the sensor's noise, the covariance, and whether to trust it.
template <typename T>
void report(const RelPoseFitConfig<T>& cfg, const PoseCorrection<T>& x, const ReducedSystem<T>& sys, T wsum,
            DampedLsqStatus solver, RelPoseFitResult<T>& out) {
  out.T_c_m = x.T_c_m;
  out.rot_c_rad = rotvec_from_quat(Quat<T>(x.C_c).normalized());
  out.ambient_sensor_uT = sys.ambient_sensor_uT;
  out.ambient_nav_uT = sys.ambient_nav_uT;
  const T dof = cfg.variant == FitVariant::kGeomagneticResidual ? T(1) : T(3);
  const T rms_norm = std::sqrt(std::fmax(T(0), sys.data_cost) / (dof * wsum));
  out.rms_uT = rms_norm * cfg.noise_uT;
  const Eigen::LLT<Eigen::Matrix<T, 6, 6>> llt(sys.H);
  if (llt.info() != Eigen::Success) {
    out.status = FitStatus::kIllConditioned;
    return;
  }
  // Column by column: a matrix right side takes Eigen's blocked triangular
  // solve, whose heap fallback the target forbids.
  for (int j = 0; j < 6; ++j) out.covariance.col(j) = llt.solve(Vec6<T>::Unit(j));
  const T pos_sigma = std::sqrt(out.covariance.template block<3, 3>(0, 0).diagonal().maxCoeff());
  if (!(pos_sigma <= cfg.max_pos_sigma_m)) {
    out.status = FitStatus::kIllConditioned;
  } else if (rms_norm > cfg.max_rms_norm) {
    out.status = FitStatus::kLargeResidual;
  } else if (solver == DampedLsqStatus::kNotConverged) {
    out.status = FitStatus::kNotConverged;
  } else {
    out.status = FitStatus::kOk;
  }
}

// The fit with one ambient model, from x, in at most `iterations` steps.
template <typename T, typename Ambient>
void solve_with(const RelPoseFit<T>& fit, const SegmentBuffer<T>& seg, const SampleSelection<T>& sel,
                const Ambient& ambient, PoseCorrection<T> x, int iterations, RelPoseFitResult<T>& out) {
  SegmentCost<T, Ambient> cost(fit, seg, sel, ambient);
  ReducedSystem<T> sys;
  const Evaluation first = cost.start(x, sys);
  if (first != Evaluation::kOk) {
    out.status = first == Evaluation::kPredictionFailed ? FitStatus::kPredictionFailed : FitStatus::kIllConditioned;
    return;
  }
  DampedLsqOptions<T> options;
  options.iterations = iterations;
  options.lambda0 = fit.config().lambda0;
  options.step_tolerance = T(1e-3);
  const DampedLsqSummary<T> summary = solve_damped_least_squares(cost, x, sys, options);
  out.iterations = summary.iterations;
  if (summary.status == DampedLsqStatus::kSingular) {
    out.status = FitStatus::kIllConditioned;
    return;
  }
  report(fit.config(), x, sys, cost.weight_sum(), summary.status, out);
}

template <typename T>
Mat3<T> first_used_attitude(const SegmentBuffer<T>& seg, const SampleSelection<T>& sel) {
  for (int i = 0; i < seg.size(); ++i)
    if (sel.use[i]) return seg[i].C_nav_from_sensor;
  return Mat3<T>::Zero();
}

}  // namespace

template <typename T>
RelPoseFitResult<T> RelPoseFit<T>::fit(const SegmentBuffer<T>& seg, const Vec3<T>& T_init, T yaw_init_rad,
                                       int iterations) const {
  RelPoseFitResult<T> out;
  out.kind = seg.kind();
  if (seg.size() < config_.min_samples) return out;
  out.pivot_n_m = seg[0].magnet_pos_n_m;
  // C_c starts as a turn about the vertical: the rigid and the heading-only
  // track models predict alike there.
  const PoseCorrection<T> start{T_init, heading_turn(yaw_init_rad)};
  SampleSelection<T> sel;
  const bool seen = select_samples(*this, seg, start, sel);
  out.used_samples = sel.used;
  if (!seen) return out;
  const int max_it = iterations < config_.iterations ? iterations : config_.iterations;
  // Variant B keeps its scalar constant (|e| with the hard iron calibrated out).
  const bool turning = (seg.kind() == SegmentKind::kSensorMoving || config_.still_sensor_turns) &&
                       config_.variant == FitVariant::kFieldMatching;
  if (!turning) {
    solve_with(*this, seg, sel, ConstantAmbient<T>(), start, max_it, out);
  } else if (seg.kind() == SegmentKind::kSensorMoving) {
    solve_with(*this, seg, sel, MovingSensorAmbient<T>(), start, max_it, out);
  } else {
    solve_with(*this, seg, sel, StillSensorAmbient<T>(first_used_attitude(seg, sel)), start, max_it, out);
  }
  return out;
}

template class SegmentBuffer<float>;
template class SegmentBuffer<double>;
template class RelPoseFit<float>;
template class RelPoseFit<double>;

}  // namespace magstride
