#include "common/relpose/relpose_fit.h"

#include <cmath>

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

template <typename T>
Mat3<T> RelPoseFit<T>::heading_turn(T heading_rad) {
  const T c = std::cos(heading_rad), sn = std::sin(heading_rad);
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

template <typename T>
bool RelPoseFit<T>::predict_with_track(const RelPoseSample<T>& s, const Vec3<T>& pivot, const Vec3<T>& T_c,
                                       const Mat3<T>& C_c, const Mat3<T>& C_track, bool rigid, Vec3<T>& b_uT,
                                       Eigen::Matrix<T, 3, 6>* J) const {
  // p = p_0 + C_track (p_i - p_0) + T_c, Q = C_c R_m, with C_track = C_c
  // (rigid) or Rz(psi) (psi following C_c's z increment):
  //   db/dth = -R_s' [(Q B) x] + A [u x] + A [a x]   (rigid: A [q x], q = u + a)
  //   db/dth = -R_s' [(Q B) x] + A [u x] + (A [a x] e_z) e_z'
  // A = R_s' Q J Q', u = s - p, a = C_track (p_i - p_0) (docs/relpose-fit.md).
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
      J->col(5) += A * Vec3<T>(arm.y(), -arm.x(), T(0));  // [a x] e_z
    }
  }
  return true;
}

template <typename T>
RelPoseFitResult<T> RelPoseFit<T>::fit(const SegmentBuffer<T>& seg, const Vec3<T>& T_init, T yaw_init_rad,
                                       int iterations) const {
  // Unknowns [T_c; rotation]; step 4's nuisance (e, o) is 6 too.
  using Mat6 = Eigen::Matrix<T, 6, 6>;
  using Vec6 = Eigen::Matrix<T, 6, 1>;
  using Jac = Eigen::Matrix<T, 3, 6>;
  RelPoseFitResult<T> out;
  out.kind = seg.kind();
  const int n = seg.size();
  if (n < config_.min_samples) return out;
  out.pivot_n_m = seg[0].magnet_pos_n_m;
  const Vec3<T> pivot = out.pivot_n_m;

  // Sample selection at the starting pose: saturated readings out, and the
  // magnet must be seen: its predicted field must vary across the segment by
  // more than min_signal (a constant field is eaten by the ambient term).
  bool use[SegmentBuffer<T>::kCapacity];
  T weight[SegmentBuffer<T>::kCapacity];
  T info[SegmentBuffer<T>::kCapacity];  // 1/sigma_i^2 relative to 1/noise^2
  Vec3<T> b_lo = Vec3<T>::Constant(T(1e30)), b_hi = Vec3<T>::Constant(T(-1e30));
  int used = 0;
  // A turn about the vertical: the rigid and the heading-only track models
  // predict alike there.
  const Mat3<T> C_init = heading_turn(yaw_init_rad);
  for (int i = 0; i < n; ++i) {
    Vec3<T> b;
    use[i] = seg[i].field_uT.allFinite() &&
             seg[i].field_uT.cwiseAbs().maxCoeff() < config_.saturation_uT &&
             predict(seg[i], pivot, T_init, C_init, b, nullptr);
    weight[i] = T(1);
    info[i] = T(1);
    if (use[i]) {
      const T rel = config_.model_rel_error * b.norm() / config_.noise_uT;
      info[i] = T(1) / (T(1) + rel * rel);
      b_lo = b_lo.cwiseMin(b);
      b_hi = b_hi.cwiseMax(b);
      ++used;
    }
  }
  out.used_samples = used;
  if (used < config_.min_samples || (b_hi - b_lo).maxCoeff() < config_.min_signal_uT) return out;

  const T inv_var = T(1) / (config_.noise_uT * config_.noise_uT);
  const T prior_w = T(1) / (config_.prior_rot_rad * config_.prior_rot_rad);

  Vec3<T> T_c = T_init;
  Mat3<T> C_c = C_init;

  // One pass: centred normal equations, weighted cost, ambient estimate.
  struct Normal {
    Mat6 H;
    Vec6 g;
    T cost;
    T data_cost;          // cost without the prior and the ridge (the rms)
    Vec3<T> ambient;      // c (still sensor) or o (moving sensor), sensor axes
    Vec3<T> ambient_nav;  // e (moving sensor), navigation frame
    Vec6 beta;            // (e; o), moving sensor
    bool ok;
  };
  // Step 4's ambient R_s,i' e + o is linear in (e, o): A_i = [R_s,i' I]. Its
  // elimination needs the sums below besides the centring sums; variant B
  // keeps its scalar constant (|e| with the hard iron calibrated out).
  const T kEarthRidge = T(1e-6);
  const bool moving = (seg.kind() == SegmentKind::kSensorMoving || config_.still_sensor_turns) &&
                      config_.variant == FitVariant::kFieldMatching;
  // Step 3's turning ambient is written c + (R_s,i - R_s,0)' e, c the
  // ambient at the first sample used: the same model as R_s,i' e + o, but
  // its e block is built from the small differences D_i = R_s,i - R_s,0,
  // not as the near-cancellation of wsum I against the o block's share,
  // which in float for a sensor that barely turns left a pivot of a few
  // epsilons (the review of 2026-12-14 found garbage fits with rms 0 there).
  // Step 4 keeps D_i = R_s,i (R_ref zero): (e; o).
  Mat3<T> R_ref = Mat3<T>::Zero();
  const bool about_ref = moving && seg.kind() == SegmentKind::kSensorStill;
  if (about_ref) {
    for (int i = 0; i < n; ++i)
      if (use[i]) {
        R_ref = seg[i].C_nav_from_sensor;
        break;
      }
  }
  // The moving-sensor sums are taken about the last pass's (e, o): the
  // ambient is ~50 uT against sub-uT residuals, and in float the reduced cost
  // would otherwise be lost in the cancellation of squares.
  Vec6 beta0 = Vec6::Zero();
  auto add_prior = [&](Normal& N, const Vec3<T>& rv) {
    for (int j = 3; j < 6; ++j) N.H(j, j) += prior_w;
    N.g.template tail<3>() -= prior_w * rv;
  };
  // Residuals of the last accumulate(), for the robust weights.
  Vec3<T> res[SegmentBuffer<T>::kCapacity];
  auto accumulate = [&](const Vec3<T>& Tc, const Mat3<T>& Cc) {
    // The prior is on C_c's rotation vector (as Ceres' angle-axis has it),
    // and so is the track's heading: C_c's z. Their Jacobians are taken as
    // the increments' (exact at C_c = I and close by: the cost each trial
    // step is judged by is exact).
    const Vec3<T> rv = rotvec_from_quat(Quat<T>(Cc).normalized());
    Normal N;
    Mat6 JtJ = Mat6::Zero();
    Vec6 Jtr = Vec6::Zero();
    Jac Jsum = Jac::Zero();
    Vec3<T> rsum = Vec3<T>::Zero();
    T wsum = T(0), rr = T(0);
    Mat3<T> Rsum = Mat3<T>::Zero();  // sum w D              (moving only; D = R_s - R_ref)
    Mat3<T> DDsum = Mat3<T>::Zero();  // sum w D D'
    Jac RJsum = Jac::Zero();  // sum w D J
    const Mat3<T> Rz = heading_turn(config_.track_turns_about_vertical ? rv.z() : T(0));
    Vec3<T> Rrsum = Vec3<T>::Zero();  // sum w D r
    N.ok = true;
    N.ambient_nav.setZero();
    N.beta.setZero();
    for (int i = 0; i < n; ++i) {
      if (!use[i]) continue;
      Vec3<T> b;
      Jac J;
      const bool ok = config_.track_turns_about_vertical ? predict_turned(seg[i], pivot, Tc, Cc, Rz, b, &J)
                                                         : predict(seg[i], pivot, Tc, Cc, b, &J);
      if (!ok) {
        N.ok = false;
        return N;
      }
      Vec3<T> r = seg[i].field_uT - b;
      if (config_.variant == FitVariant::kGeomagneticResidual) {
        // Variant B: the magnitude of what the magnet does not explain must
        // be the (segment's constant) geomagnetic magnitude. One scalar
        // residual per sample, the constant eliminated like variant A's
        // vector: row 0 carries d|y - b|/dx = -(u' db/dx), u the unit residual.
        const T e = r.norm();
        if (!(e > T(1e-6))) {
          N.ok = false;
          return N;
        }
        const Eigen::Matrix<T, 1, 6> row = (r / e).transpose() * J;
        J.setZero();
        J.row(0) = row;
        r = Vec3<T>(e, T(0), T(0));
      }
      res[i] = r;
      Mat3<T> D;  // R_s,i - R_ref (moving only)
      if (moving) {
        D = seg[i].C_nav_from_sensor - R_ref;
        r -= D.transpose() * beta0.template head<3>() + beta0.template tail<3>();
      }
      const T w = weight[i] * info[i];
      JtJ.noalias() += w * J.transpose().lazyProduct(J);
      Jtr.noalias() += w * J.transpose().lazyProduct(r);
      Jsum += w * J;
      rsum += w * r;
      rr += w * r.squaredNorm();
      wsum += w;
      if (moving) {
        Rsum += w * D;
        if (about_ref) DDsum.noalias() += w * D.lazyProduct(D.transpose());
        RJsum.noalias() += w * D.lazyProduct(J);
        Rrsum.noalias() += w * D.lazyProduct(r);
      }
    }
    if (moving) {
      // Reduced normal equations: with M = sum w A'A, K = sum w A'J,
      // a = sum w A'r (A_i = [D_i' I], A'A = [D D'  D; D'  I]; step 4's
      // D D' = R_s R_s' = I), r taken about beta0:
      // H = J'WJ - K' M^-1 K, g = J'Wr - K' M^-1 a, beta = beta0 + M^-1 a.
      // A swing turns the foot mostly about one axis, along which e and o
      // cannot be told apart: a ridge of kEarthRidge on e gives that share
      // to o. Larger ridges bias the rotation where the axis wanders (on a
      // noise-free synthetic swing: 1e-3 17 mrad, 1e-4 1.7, 1e-6 0.2); a
      // swing about one fixed axis still solves in float at 1e-6 and 1e-8.
      const T rho = kEarthRidge * wsum;
      Mat6 M;
      M.template block<3, 3>(0, 0) =
          about_ref ? Mat3<T>(DDsum + Mat3<T>::Identity() * rho) : Mat3<T>(Mat3<T>::Identity() * (wsum + rho));
      M.template block<3, 3>(0, 3) = Rsum;
      M.template block<3, 3>(3, 0) = Rsum.transpose();
      M.template block<3, 3>(3, 3) = Mat3<T>::Identity() * wsum;
      Mat6 K;
      K.template block<3, 6>(0, 0) = RJsum;
      K.template block<3, 6>(3, 0) = Jsum;
      Vec6 a_s;
      a_s.template head<3>() = Rrsum;
      a_s.template tail<3>() = rsum;
      Vec6 a = a_s;  // the ridge acts on the whole e, not the step
      a.template head<3>() -= rho * beta0.template head<3>();
      const Eigen::LLT<Mat6> m_llt(M);
      if (m_llt.info() != Eigen::Success) {
        N.ok = false;
        return N;
      }
      Mat6 MiK;  // column by column: no blocked solve (heap fallback)
      for (int j = 0; j < 6; ++j) MiK.col(j) = m_llt.solve(Vec6(K.col(j)));
      const Vec6 dbeta = m_llt.solve(a);
      const Vec6 beta = beta0 + dbeta;
      N.H = inv_var * (JtJ - K.transpose().lazyProduct(MiK));
      N.g = inv_var * (Jtr - MiK.transpose().lazyProduct(a));
      // Data part at beta: r'Wr - 2 a_s'db + db'M db, with M db = a - rho [de; 0].
      const T de2 = dbeta.template head<3>().squaredNorm();
      N.data_cost = inv_var * (rr - T(2) * a_s.dot(dbeta) + dbeta.dot(a) - rho * de2);
      N.cost = N.data_cost + inv_var * rho * beta.template head<3>().squaredNorm() + prior_w * rv.squaredNorm();
      N.ambient_nav = beta.template head<3>();
      N.ambient = beta.template tail<3>();
      N.beta = beta;
      add_prior(N, rv);
      return N;
    }
    const Jac Jm = Jsum / wsum;
    const Vec3<T> rm = rsum / wsum;
    N.H = inv_var * (JtJ - wsum * Jm.transpose().lazyProduct(Jm));
    N.g = inv_var * (Jtr - wsum * Jm.transpose().lazyProduct(rm));
    N.data_cost = inv_var * (rr - wsum * rm.squaredNorm());
    N.cost = N.data_cost + prior_w * rv.squaredNorm();
    N.ambient = rm;
    add_prior(N, rv);
    return N;
  };
  // Huber weights from the residuals of the accepted linearisation point.
  auto refresh_weights = [&](const Normal& Nw) {
    const T k = config_.huber_k;
    for (int i = 0; i < n; ++i) {
      if (!use[i]) continue;
      Vec3<T> c = Nw.ambient;
      if (moving) c += (seg[i].C_nav_from_sensor - R_ref).transpose() * Nw.ambient_nav;
      const T e = (res[i] - c).norm() * std::sqrt(info[i]) / config_.noise_uT;
      weight[i] = e <= k ? T(1) : k / e;
    }
  };

  Normal N = accumulate(T_c, C_c);
  if (N.ok && moving) {
    beta0 = N.beta;  // again about the ambient just found
    N = accumulate(T_c, C_c);
  }
  refresh_weights(N);
  if (!N.ok) return out;
  T lambda = config_.lambda0;
  T last_step = T(0);
  const int max_it = iterations < config_.iterations ? iterations : config_.iterations;
  for (int it = 0; it < max_it; ++it) {
    out.iterations = it + 1;
    Mat6 A = N.H;
    for (int j = 0; j < 6; ++j) A(j, j) += lambda * N.H(j, j);
    const Eigen::LLT<Mat6> llt(A);
    if (llt.info() != Eigen::Success) {
      out.status = FitStatus::kIllConditioned;
      return out;
    }
    const Vec6 dx = llt.solve(N.g);
    const Vec3<T> T_try = T_c + dx.template segment<3>(0);
    const Mat3<T> C_try = quat_from_rotvec(Vec3<T>(dx.template segment<3>(3))).toRotationMatrix() * C_c;
    const Normal Nt = accumulate(T_try, C_try);
    if (Nt.ok && Nt.cost < N.cost) {
      T_c = T_try;
      C_c = C_try;
      // The trial pass already linearised at the new point (with the current
      // weights); only the robust weights are refreshed from its residuals.
      N = Nt;
      refresh_weights(N);
      // Relinearise under the new weights: the next trial is judged by the
      // cost these weights give (found by the Ceres cross-check: comparing
      // against the old weights' cost stopped half the fits short of the
      // optimum, up to 9 mm and 40 mrad away).
      beta0 = N.beta;
      N = accumulate(T_c, C_c);
      lambda *= T(0.1);
      last_step = dx.norm();
    } else {
      lambda *= T(10);
      last_step = T(0);
    }
  }

  out.T_c_m = T_c;
  out.rot_c_rad = rotvec_from_quat(Quat<T>(C_c).normalized());
  out.ambient_sensor_uT = N.ambient;
  out.ambient_nav_uT = N.ambient_nav;
  T wsum = T(0);
  for (int i = 0; i < n; ++i) wsum += use[i] ? weight[i] * info[i] : T(0);
  // Weighted rms residual in units of each sample's sigma (1 when the model
  // explains the readings to their noise), and in uT at the sensor's noise.
  const T dof = config_.variant == FitVariant::kGeomagneticResidual ? T(1) : T(3);
  const T rms_norm = std::sqrt(std::fmax(T(0), N.data_cost) / (dof * wsum));
  out.rms_uT = rms_norm * config_.noise_uT;
  const Eigen::LLT<Mat6> llt(N.H);
  if (llt.info() != Eigen::Success) {
    out.status = FitStatus::kIllConditioned;
    return out;
  }
  // Column by column: a matrix right side takes Eigen's blocked triangular
  // solve, whose heap fallback the target forbids.
  for (int j = 0; j < 6; ++j) out.covariance.col(j) = llt.solve(Vec6::Unit(j));
  const T pos_sigma = std::sqrt(out.covariance.template block<3, 3>(0, 0).diagonal().maxCoeff());
  if (!(pos_sigma <= config_.max_pos_sigma_m)) {
    out.status = FitStatus::kIllConditioned;
  } else if (rms_norm > config_.max_rms_norm) {
    out.status = FitStatus::kLargeResidual;
  } else if (last_step > T(1e-3)) {
    out.status = FitStatus::kNotConverged;
  } else {
    out.status = FitStatus::kOk;
  }
  return out;
}

template class SegmentBuffer<float>;
template class SegmentBuffer<double>;
template class RelPoseFit<float>;
template class RelPoseFit<double>;

}  // namespace magstride
