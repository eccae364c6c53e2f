#include "common/relpose/relpose_corrector.h"

#include <cmath>

namespace magstride {

template <typename T>
RelPoseCorrector<T>::RelPoseCorrector(const RelPoseConfig<T>& config)
    : config_(config),
      fit_(config.fit, DipoleField<T>(Vec3<T>(T(0), T(0), config.magnet_moment_Am2), Vec3<T>::Zero())) {}

template <typename T>
void RelPoseCorrector<T>::merge_frames(FootNavigator<T>& left, const FootNavigator<T>& right) {
  NavState<T>& L = left.mutable_state();
  const NavState<T>& R = right.state();
  const Mat3<T> CR = R.q_nav_from_body.toRotationMatrix();
  const Mat3<T> CL = L.q_nav_from_body.toRotationMatrix();
  // Headings of the body x axes (square roots only: eigen.h).
  const T nR = std::sqrt(CR(0, 0) * CR(0, 0) + CR(1, 0) * CR(1, 0));
  const T nL = std::sqrt(CL(0, 0) * CL(0, 0) + CL(1, 0) * CL(1, 0));
  // Rotate the left frame so its heading equals the right's (parallel feet),
  // then place it at the donning offset.
  const Quat<T> dq = quat_from_rotvec(Vec3<T>(T(0), T(0), config_.initial_relative_yaw_rad)) *
                     yaw_quat_between<T>(CL(0, 0) / nL, CL(1, 0) / nL, CR(0, 0) / nR, CR(1, 0) / nR);
  const Quat<T> qyaw = yaw_quat_between<T>(T(1), T(0), CR(0, 0) / nR, CR(1, 0) / nR);
  L.q_nav_from_body = (dq * L.q_nav_from_body).normalized();
  L.vel_n_mps = dq * L.vel_n_mps;
  L.pos_n_m = R.pos_n_m + qyaw * config_.initial_offset_m;
  auto& P = left.mutable_filter().covariance();
  using F = ErrorStateFilter<T>;
  const T sp = config_.initial_pos_sigma_m, sy = config_.initial_yaw_sigma_rad;
  P.template block<3, F::kN>(F::kPos, 0).setZero();
  P.template block<F::kN, 3>(0, F::kPos).setZero();
  for (int i = 0; i < 3; ++i) P(F::kPos + i, F::kPos + i) = sp * sp;
  P.row(F::kAtt + 2).setZero();
  P.col(F::kAtt + 2).setZero();
  P(F::kAtt + 2, F::kAtt + 2) = sy * sy;
  merged_ = true;
  anchor_m_ = magnet_pos_m(left);
  anchor_stale_ = false;
  // The donning pose is a guess: the first fits may move the foot further
  // than one step's drift (measured: seed 962 of straight59 lost lock for the
  // whole walk when its first, 12 cm correction met the 10 cm gate).
  reacquire_fits_ = 3;
}

template <typename T>
Vec3<T> RelPoseCorrector<T>::foot_move(const Vec3<T>& lever, const Vec3<T>& T_c, const Mat3<T>& A, bool inverse) {
  // G: A = C_c about p_0, then T_c; G^-1: T_c undone first, then A = C_c'.
  if (inverse) return A * (lever - T_c) - lever;
  return A * lever + T_c - lever;
}

template <typename T>
void RelPoseCorrector<T>::pose_measurement(const RelPoseFitResult<T>& r, const Vec3<T>& q, bool inverse,
                                          Eigen::Matrix<T, 6, 1>& z, Eigen::Matrix<T, 6, 6>& G) {
  // G moves the magnet's track: C_c about p_0, then T_c. A foot at q moved by
  // G changes its pose error by z = [C_c (q - p_0) + T_c - (q - p_0); rot],
  // dz = [dT - [(q - p_0) x] dth; dth]. The same relative pose is the other
  // foot moved by G^-1: z = [C_c' (q - p_0 - T_c) - (q - p_0); -rot], with the
  // fit's left increments (C_c' <- C_c' exp(-[dth x])):
  // dz = [-C_c' dT + C_c' [(q - p_0 - T_c) x] dth; -dth].
  const Mat3<T> C = quat_from_rotvec(r.rot_c_rad).toRotationMatrix();
  const Vec3<T> lever = q - r.pivot_n_m;
  G.setZero();
  if (!inverse) {
    z.template head<3>() = foot_move(lever, r.T_c_m, C, false);
    z.template tail<3>() = r.rot_c_rad;
    G.setIdentity();
    G.template block<3, 3>(0, 3) = -skew(lever);
    return;
  }
  const Vec3<T> v = lever - r.T_c_m;
  z.template head<3>() = foot_move(lever, r.T_c_m, C.transpose(), true);
  z.template tail<3>() = -r.rot_c_rad;
  G.template block<3, 3>(0, 0) = -C.transpose();
  G.template block<3, 3>(0, 3) = C.transpose() * skew(v);
  G.template block<3, 3>(3, 3) = -Mat3<T>::Identity();
}

template <typename T>
void RelPoseCorrector<T>::apply(FootNavigator<T>& left, FootNavigator<T>& right, SegmentKind kind,
                                const RelPoseFitResult<T>& r, bool searched, T search_reach) {
  // Step 3 corrects the magnet (left) foot by G, step 4 the magnetometer
  // (right) foot by G^-1 (the fit always moves the magnet's track).
  const bool step4 = kind == SegmentKind::kSensorMoving;
  FootNavigator<T>& moved = step4 ? right : left;
  FootNavigator<T>& other = step4 ? left : right;
  const Vec3<T>& q_moved = step4 ? lever_right_m_ : lever_left_m_;
  const Vec3<T>& q_other = step4 ? lever_left_m_ : lever_right_m_;
  using F = ErrorStateFilter<T>;
  if (config_.mode == CorrectionMode::kPatent || config_.mode == CorrectionMode::kChain) {
    // Steps 3-4 as written reset the foot's rotation by all of C_c. Measured:
    // applying C_c's tilt made the walk diverge (the fit's tilt, a few degrees
    // uncertain, replaces a tilt that ZUPT and gravity know to a fraction of
    // a degree, and the next swing integrates gravity through the error). So
    // the position takes T_c and the rotation about the vertical, the
    // attitude only that heading part of C_c (docs/relpose-fit.md).
    NavState<T>& S = moved.mutable_state();
    const Vec3<T> yaw_only(T(0), T(0), step4 ? (config_.patent_step4_yaw ? -r.rot_c_rad.z() : T(0)) : r.rot_c_rad.z());
    const Quat<T> qz = quat_from_rotvec(yaw_only);
    const Mat3<T> Cz = qz.toRotationMatrix();
    const Vec3<T> lever = q_moved - r.pivot_n_m;
    S.pos_n_m += foot_move(lever, r.T_c_m, Cz, step4);
    S.vel_n_mps = Cz * S.vel_n_mps;
    S.q_nav_from_body = (qz * S.q_nav_from_body).normalized();
    const bool share = config_.patent_share_heading || config_.mode == CorrectionMode::kChain;
    if (share && yaw_only.z() != T(0)) {
      // The fit fixed the feet's relative heading; which foot's gyro was
      // wrong it cannot say. Both turn back together about the standing
      // foot by the standing foot's share (by the two heading variances),
      // so the pair's heading stays the average of both gyros' instead of
      // following the standing foot's alone; the relative pose just set is
      // kept. Measured (straight59, 20 seeds, with step 4): body 0.477 ->
      // 0.294 m; the lone standing foot's heading drift had become the
      // pair's (docs/relpose-fit.md, "Sharing the heading").
      const int k = F::kAtt + 2;
      auto& P_moved = moved.mutable_filter().covariance();
      const T var_m = P_moved(k, k);
      const T var_o = other.mutable_filter().covariance()(k, k);
      const T share_other = var_o / (var_m + var_o);
      const Quat<T> qb = quat_from_rotvec(Vec3<T>(T(0), T(0), -share_other * yaw_only.z()));
      const Mat3<T> Cb = qb.toRotationMatrix();
      NavState<T>& O = other.mutable_state();
      S.pos_n_m = O.pos_n_m + Cb * (S.pos_n_m - O.pos_n_m);
      S.vel_n_mps = Cb * S.vel_n_mps;
      S.q_nav_from_body = (qb * S.q_nav_from_body).normalized();
      O.vel_n_mps = Cb * O.vel_n_mps;
      O.q_nav_from_body = (qb * O.q_nav_from_body).normalized();
      // Reset, the moved foot's heading is now as uncertain as the other's:
      // the first fit takes the donning guess (initial_yaw_sigma_rad) on the
      // moved foot alone, later ones are split by how far each filter's yaw
      // variance grew since (the foot that just swung takes more; a
      // constant-rate split measured worse, docs/relpose-fit.md). The
      // fit's own yaw variance is left out: with it (its
      // covariance says ~14 mrad, from the 8 % model-error allowance) the
      // moved foot kept a share near 1 and the pair followed the standing
      // foot again (body 0.557 m on 10 seeds, against 0.315 without).
      if (var_o < var_m) {
        P_moved.row(k).setZero();
        P_moved.col(k).setZero();
        P_moved(k, k) = var_o;
      }
    }
    ++counters_.applied;
    if (step4) ++counters_.swing_applied;
    return;
  }
  // Fused: the implied error of the moved foot's pose now, with the fit's
  // covariance mapped through its Jacobian.
  Eigen::Matrix<T, 6, 1> z;
  Eigen::Matrix<T, 6, 6> G;
  pose_measurement(r, q_moved, step4, z, G);
  const Eigen::Matrix<T, 6, 6> Rm = G * r.covariance * G.transpose();
  if (searched) {
    // A searched fit is there because the foot's own position is known to a
    // stride at best: its position variance is opened to the search's reach
    // (half of it as sigma) so the gate judges the fit against that, not
    // against what the filter believed before it lost the magnet.
    auto& P = moved.mutable_filter().covariance();
    for (int i = 0; i < 3; ++i) P(F::kPos + i, F::kPos + i) += T(0.25) * search_reach * search_reach;
  }
  // The fit measures the difference of the two feet's errors. Both feet
  // share it by their own uncertainty (each filter sees the other's pose
  // covariance as measurement noise, so the gains are P_a (P_a + P_b + R)^-1
  // and the midpoint moves only as far as one foot is less certain than the
  // other); the cross-covariance this creates is not kept (two filters, not
  // one joint filter): docs/relpose-fit.md. Without the split the other foot
  // is taken as known and the moved foot follows it.
  auto pose_block = [](const typename F::Cov& P) {
    Eigen::Matrix<T, 6, 6> B;
    const int idx[6] = {F::kPos, F::kPos + 1, F::kPos + 2, F::kAtt, F::kAtt + 1, F::kAtt + 2};
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) B(i, j) = P(idx[i], idx[j]);
    return B;
  };
  const Eigen::Matrix<T, 6, 6> P_moved = pose_block(moved.mutable_filter().covariance());
  const Eigen::Matrix<T, 6, 6> P_other = pose_block(other.mutable_filter().covariance());
  T nis = T(0);
  const Eigen::Matrix<T, 6, 6> R_moved = config_.fused_both_feet ? Eigen::Matrix<T, 6, 6>(Rm + P_other) : Rm;
  if (!moved.mutable_filter().update_pose(moved.mutable_state(), z, R_moved, config_.gate_chi2, &nis)) {
    ++counters_.rejected_gate;
    return;
  }
  ++counters_.applied;
  if (step4) ++counters_.swing_applied;
  if (!config_.fused_both_feet) return;
  // The other foot's share is applied at the next step: one 6-dof update per
  // cycle keeps the worst cycle where it was (docs/firmware.md); the error
  // it corrects does not change in 2.5 ms. Already gated, with the moved
  // foot's update, as one measurement.
  Eigen::Matrix<T, 6, 6> Go;
  pose_measurement(r, q_other, !step4, other_z_, Go);
  other_R_ = Go * r.covariance * Go.transpose() + P_moved;
  other_foot_ = step4 ? 0 : 1;
}

template <typename T>
Vec3<T> RelPoseCorrector<T>::correction_move(SegmentKind kind, const RelPoseFitResult<T>& r) const {
  const Mat3<T> C = quat_from_rotvec(r.rot_c_rad).toRotationMatrix();
  const bool step4 = kind == SegmentKind::kSensorMoving;
  const Vec3<T> lever = (step4 ? lever_right_m_ : lever_left_m_) - r.pivot_n_m;
  return foot_move(lever, r.T_c_m, step4 ? Mat3<T>(C.transpose()) : C, step4);
}

template <typename T>
void RelPoseCorrector<T>::pose_back(int foot, const NavState<T>& now, T f, Vec3<T>& pos, Mat3<T>& C) const {
  if (!(f > T(0))) {
    pos = now.pos_n_m;
    C = now.q_nav_from_body.toRotationMatrix();
    return;
  }
  pos = now.pos_n_m + f * (prev_pos_m_[foot] - now.pos_n_m);
  // nlerp: one step turns a foot by at most ~0.04 rad, where it equals slerp
  // to 1e-4 of the angle.
  const Quat<T>& a = now.q_nav_from_body;
  Quat<T> b = prev_q_[foot];
  if (a.dot(b) < T(0)) b.coeffs() = -b.coeffs();
  Quat<T> q;
  q.coeffs() = (T(1) - f) * a.coeffs() + f * b.coeffs();
  C = q.normalized().toRotationMatrix();
}

template <typename T>
bool RelPoseCorrector<T>::step(FootNavigator<T>& left, FootNavigator<T>& right,
                               const FootOutput<T>& oL, const FootOutput<T>& oR,
                               const Vec3<T>& mag_uT, bool mag_valid, int32_t mag_age_us,
                               RelPoseFitResult<T>* result) {
  if (config_.mode == CorrectionMode::kClassical || !oL.valid || !oR.valid) {
    have_prev_ = false;
    return false;
  }
  if (other_foot_ >= 0) {
    FootNavigator<T>& o = other_foot_ == 0 ? left : right;
    const NavState<T> before = o.state();
    T nis = T(0);
    o.mutable_filter().update_pose(o.mutable_state(), other_z_, other_R_, T(1e30), &nis);
    // The previous step's pose (the interpolation's other end) moves with it.
    prev_pos_m_[other_foot_] += o.state().pos_n_m - before.pos_n_m;
    prev_q_[other_foot_] =
        (o.state().q_nav_from_body * before.q_nav_from_body.conjugate() * prev_q_[other_foot_]).normalized();
    other_foot_ = -1;
  }
  T f = T(0);
  // In unsigned arithmetic, exact when later: the screen lets a foot restart
  // across a gap from any stamp (one near INT64_MIN, corrupt, then the
  // stream's), and the int64 difference overflowed (the SIL fuzzer's find).
  const bool later = oR.time_us > prev_time_us_;
  const uint64_t dt_us = static_cast<uint64_t>(oR.time_us) - static_cast<uint64_t>(prev_time_us_);
  if (have_prev_ && mag_age_us > 0 && later) {
    f = T(mag_age_us) / T(dt_us);
    if (f > T(1)) f = T(1);
  }
  const bool ran = step_at(left, right, oL, oR, mag_uT, mag_valid, f, result);
  have_prev_ = true;
  prev_time_us_ = oR.time_us;
  prev_pos_m_[0] = left.state().pos_n_m;
  prev_q_[0] = left.state().q_nav_from_body;
  prev_pos_m_[1] = right.state().pos_n_m;
  prev_q_[1] = right.state().q_nav_from_body;
  return ran;
}

template <typename T>
bool RelPoseCorrector<T>::step_at(FootNavigator<T>& left, FootNavigator<T>& right, const FootOutput<T>& oL,
                                  const FootOutput<T>& oR, const Vec3<T>& mag_uT, bool mag_valid, T back,
                                  RelPoseFitResult<T>* result) {
  if (!merged_) {
    if (oL.aligned && oR.aligned && oL.in_stance && oR.in_stance) {
      merge_frames(left, right);
    }
    return false;
  }
  if (anchor_stale_) {
    anchor_m_ = magnet_pos_m(left);
    anchor_stale_ = false;
  }
  if (oR.event == StanceEvent::kStanceStart) segment_.clear();
  if (oL.event == StanceEvent::kStanceStart) swing_segment_.clear();
  const bool swing_fits =
      (config_.sensor_swing_fits || config_.mode == CorrectionMode::kChain) && !searching_;
  if (mag_valid && (oR.in_stance || (swing_fits && oL.in_stance))) {
    RelPoseSample<T> s;
    Vec3<T> pR, pL;
    Mat3<T> CR, CL;
    pose_back(1, right.state(), back, pR, CR);
    pose_back(0, left.state(), back, pL, CL);
    s.sensor_pos_n_m = pR + CR * config_.magnetometer_pos_right_body_m;
    s.C_nav_from_sensor = CR;
    s.magnet_pos_n_m = pL + CL * config_.magnet_pos_left_body_m;
    s.C_nav_from_magnet = CL * config_.C_left_body_from_magnet;
    s.field_uT = mag_uT;
    if (oR.in_stance) segment_.push(s);
    if (swing_fits && oL.in_stance) swing_segment_.push(s);
  }
  // Which segment ends here (the magnetometer foot's first when both do).
  SegmentBuffer<T>* ended = nullptr;
  if (oR.event == StanceEvent::kStanceEnd) {
    ended = &segment_;
  } else if (oL.event == StanceEvent::kStanceEnd && swing_fits) {
    ended = &swing_segment_;
  }
  if (oL.event == StanceEvent::kStanceEnd && ended == &segment_) swing_segment_.clear();
  if (config_.apply_delay_samples > 0) {
    bool ran = false;
    if (due_in_ > 0 && --due_in_ == 0) {
      ran = land_pending(left, right, result);
    } else if (ended && due_in_ > 0 && pending_search_) {
      // A searched fit's correction waits longer (search_delay_factor), but
      // not past the next segment's end, which would otherwise be dropped as
      // busy (at a lower sample rate or a running stride): it lands here.
      ran = land_pending(left, right, result);
    }
    if (due_in_ < 0 && handoff_.load(std::memory_order_acquire) == kDone) {
      handoff_.store(kIdle, std::memory_order_release);  // landed, or a late result dropped
    }
    if (!ended) return ran;
    if (handoff_.load(std::memory_order_acquire) != kIdle || due_in_ > 0) {
      ++counters_.busy;
      ended->clear();
      return ran;
    }
    const bool still = ended == &segment_;
    pending_ = *ended;
    ended->clear();
    pending_left_pos_m_ = left.state().pos_n_m;
    pending_right_pos_m_ = right.state().pos_n_m;
    pending_search_ = still && searching_;
    pending_cursor_ = pending_search_ ? take_search_cursor() : 0;
    pending_anchor_m_ = anchor_m_;
    pending_heading_reach_m_ = heading_reach_m(magnet_pos_m(left), anchor_m_);
    due_in_ = config_.apply_delay_samples * (pending_search_ && config_.search_delay_factor > 1 ? config_.search_delay_factor : 1);
    handoff_.store(kQueued, std::memory_order_release);
    if (config_.fit_in_step) run_pending_fit();
    return ran;
  }
  if (!ended) return false;
  const bool still = ended == &segment_;
  const bool search = still && searching_;
  const RelPoseFitResult<T> r = run_fit(*ended, search, search ? take_search_cursor() : 0, anchor_m_);
  const SegmentKind kind = ended->kind();
  const T reach = heading_reach_m(magnet_pos_m(left), anchor_m_);
  ended->clear();
  lever_left_m_ = left.state().pos_n_m;
  lever_right_m_ = right.state().pos_n_m;
  finish(left, right, kind, r, search, reach, result);
  return true;
}

template <typename T>
void RelPoseCorrector<T>::search_entry(int e, int& kind, int& rank, T& sign) const {
  sign = e % 2 ? T(-1) : T(1);
  int pair = e / 2;
  const int ranks[3] = {config_.search_steps, config_.search_cross_steps, config_.search_heading_steps};
  int top = 0;
  for (int k = 0; k < 3; ++k) top = ranks[k] > top ? ranks[k] : top;
  kind = 0;
  rank = 1;
  for (int m = 1; m <= top; ++m)
    for (int k = 0; k < 3; ++k) {
      if (m > ranks[k]) continue;
      if (pair-- == 0) {
        kind = k;
        rank = m;
        return;
      }
    }
}

template <typename T>
RelPoseFitResult<T> RelPoseCorrector<T>::run_fit(const SegmentBuffer<T>& seg, bool search, int cursor,
                                                 const Vec3<T>& anchor_m) const {
  const RelPoseFitResult<T> first = fit_.fit(seg);
  const int n = seg.size();
  if (!search || first.status == FitStatus::kOk || n < 2) return first;
  // Along the magnet foot's travel during the segment (it swings past the
  // standing magnetometer foot): where a stride's error lies; across it;
  // and turned about the anchor (a heading error since the lock). Coarse: a
  // few cheap starts (a start that is right but far may end "not
  // converged"); fine: a full fit from the lowest-rms coarse end.
  Vec3<T> dir = seg[n - 1].magnet_pos_n_m - seg[0].magnet_pos_n_m;
  dir.z() = T(0);
  const T len = dir.norm();
  bool have = first.status == FitStatus::kNotConverged && first.T_c_m.allFinite();
  RelPoseFitResult<T> coarse = first;
  const int size = search_pattern_size();
  if (len > T(0.05) && size > 0) {
    dir *= T(1) / len;
    const Vec3<T> across(-dir.y(), dir.x(), T(0));
    const int starts = config_.search_starts_per_segment < size ? config_.search_starts_per_segment : size;
    for (int j = 0; j < starts; ++j) {
      int kind, rank;
      T sign;
      search_entry((cursor + j) % size, kind, rank, sign);
      Vec3<T> T0;
      T yaw0 = T(0);
      if (kind == 2) {
        yaw0 = sign * T(rank) * config_.search_heading_step_rad;
        T0 = heading_start_T_c(anchor_m, seg[0].magnet_pos_n_m, yaw0);
      } else {
        T0 = (kind == 0 ? dir : across) * (sign * T(rank) * config_.search_step_m);
      }
      const RelPoseFitResult<T> r = fit_.fit(seg, T0, yaw0, config_.search_coarse_iterations);
      const bool usable = r.status == FitStatus::kOk || r.status == FitStatus::kNotConverged;
      if (usable && r.T_c_m.allFinite() && (!have || r.rms_uT < coarse.rms_uT)) {
        coarse = r;
        have = true;
      }
    }
  }
  if (!have) return first;
  const RelPoseFitResult<T> fine = fit_.fit(seg, coarse.T_c_m, coarse.rot_c_rad.z(), fit_.config().iterations);
  return fine.status == FitStatus::kOk ? fine : first;
}

template <typename T>
bool RelPoseCorrector<T>::run_pending_fit() {
  if (handoff_.load(std::memory_order_acquire) != kQueued) return false;
  pending_result_ = run_fit(pending_, pending_search_, pending_cursor_, pending_anchor_m_);
  handoff_.store(kDone, std::memory_order_release);
  return true;
}

template <typename T>
bool RelPoseCorrector<T>::land_pending(FootNavigator<T>& left, FootNavigator<T>& right,
                                       RelPoseFitResult<T>* result) {
  due_in_ = -1;
  if (handoff_.load(std::memory_order_acquire) != kDone) {
    ++counters_.late;  // still running: its buffer frees when it is done
    return false;
  }
  // The error the fit measured is the one at the stance end: the lever of
  // its rotation is where the foot was then (the foot's own drift since is
  // not in the fit: over the plain delay, 0.2 s, small next to the fit's
  // uncertainty; a searched segment's may land a step later).
  lever_left_m_ = pending_left_pos_m_;
  lever_right_m_ = pending_right_pos_m_;
  finish(left, right, pending_.kind(), pending_result_, pending_search_, pending_heading_reach_m_, result);
  return true;
}

template <typename T>
void RelPoseCorrector<T>::finish(FootNavigator<T>& left, FootNavigator<T>& right, SegmentKind kind,
                                 const RelPoseFitResult<T>& r, bool searched, T heading_reach,
                                 RelPoseFitResult<T>* result) {
  ++counters_.fits;
  if (kind == SegmentKind::kSensorMoving) ++counters_.swing_fits;
  if (searched) ++counters_.searched;
  // The window is judged before this fit counts against it.
  T limit = reacquire_fits_ > 0 ? config_.reacquire_correction_m : config_.max_correction_m;
  const T reach = !searched ? T(0) : heading_reach > search_reach_m() ? heading_reach : search_reach_m();
  if (searched) limit = reach + config_.max_correction_m;
  if (reacquire_fits_ > 0) --reacquire_fits_;
  ++counters_.by_status[static_cast<int>(r.status) % 5];
  bool landed = false;
  if (r.status == FitStatus::kOk) {
    if (correction_move(kind, r).norm() > limit || r.rot_c_rad.norm() > config_.max_correction_rad) {
      ++counters_.rejected_size;
    } else {
      const uint32_t before = counters_.applied;
      apply(left, right, kind, r, searched, reach);
      landed = counters_.applied > before;
    }
  } else {
    ++counters_.rejected_fit;
  }
  if (result) *result = r;
  // The lock (and the search) follow the magnet foot's fits only: a step-4
  // fit is not run while searching, and its corrections are of the other foot.
  if (kind == SegmentKind::kSensorMoving) return;
  if (landed) {
    searching_ = false;
    failures_in_row_ = 0;
    anchor_m_ = magnet_pos_m(left);
  } else if (++failures_in_row_ >= config_.search_after_failures) {
    // Lock lost (a stuck sensor, a slip, a gap's restart) or never found (a
    // donning guess too far off): after search_after_failures fits in a row
    // that did not land, search.
    searching_ = true;
  }
}

template class RelPoseCorrector<float>;
template class RelPoseCorrector<double>;

}  // namespace magstride
