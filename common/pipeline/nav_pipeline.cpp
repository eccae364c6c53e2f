#include "common/pipeline/nav_pipeline.h"

#include <cmath>

namespace magstride {

namespace {
template <typename T>
T yaw_of(const NavState<T>& s) {
  const Mat3<T> C = s.q_nav_from_body.toRotationMatrix();
  return atan2_det(C(1, 0), C(0, 0));
}

// Angle difference into [-pi, pi].
template <typename T>
T wrap_pi(T a) {
  return std::remainder(a, T(2.0 * 3.14159265358979323846));
}

template <typename T>
T median3(T a, T b, T c) {
  return a > b ? (b > c ? b : (a > c ? c : a)) : (a > c ? a : (b > c ? c : b));
}

// cos and sin of yaw_of(s), from the rotation matrix (square root only).
template <typename T>
void heading_cs(const NavState<T>& s, T& c, T& sn) {
  const Mat3<T> C = s.q_nav_from_body.toRotationMatrix();
  const T h = std::sqrt(C(0, 0) * C(0, 0) + C(1, 0) * C(1, 0));
  c = h > T(1e-6) ? C(0, 0) / h : T(1);
  sn = h > T(1e-6) ? C(1, 0) / h : T(0);
}
}  // namespace

template <typename T>
NavPipeline<T>::NavPipeline(const PipelineConfig<T>& config)
    : config_(config),
      feet_{FootNavigator<T>(config.foot[kLeftFoot]), FootNavigator<T>(config.foot[kRightFoot])},
      corrector_(config.relpose),
      screens_{SampleScreen<T>(config.screen[kLeftFoot]), SampleScreen<T>(config.screen[kRightFoot])} {
  for (int i = 0; i < kFootCount; ++i) good_P_[i] = feet_[i].filter().covariance();
}

template <typename T>
bool NavPipeline<T>::healthy(const FootNavigator<T>& nav, bool full, bool& non_finite) {
  const NavState<T>& s = nav.state();
  const auto& P = nav.filter().covariance();
  constexpr int n = ErrorStateFilter<T>::kN;
  // Every step: the state and the diagonal. A non-finite value anywhere in P
  // reaches the diagonal at the next predict (F P F^T mixes every entry
  // into it), so a diagonal check finds it a step later at most.
  non_finite = !(s.pos_n_m.allFinite() && s.vel_n_mps.allFinite() && s.q_nav_from_body.coeffs().allFinite() &&
                 s.accel_bias_b_mps2.allFinite() && s.gyro_bias_b_radps.allFinite() && P.diagonal().allFinite());
  if (non_finite) return false;
  const T qn = s.q_nav_from_body.squaredNorm();
  if (!(qn > T(0.5) && qn < T(1.5))) return false;
  for (int i = 0; i < n; ++i)
    if (!(P(i, i) >= T(0))) return false;
  if (!full) return true;
  non_finite = !P.allFinite();
  if (non_finite) return false;
  // 1 % of slack: a correlation computed as 1.0001 from rounding is no
  // failure; a lost positive definiteness shows far beyond it.
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (P(i, j) * P(i, j) > T(1.01) * P(i, i) * P(j, j)) return false;
  return true;
}

template <typename T>
void NavPipeline<T>::guard(int i, PipelineOutput<T>& out) {
  // The full check (and the capture of a good state) at each stance end:
  // once a stride, where the state is at its best (the stance's ZUPTs done)
  // and the foot about to swing; the cheap part every step (measured on the
  // M7: the full check and capture at every stance sample cost 7,600
  // instructions a two-foot sample, 1.2 % of the CPU).
  const bool full = out.foot[i].valid && out.foot[i].aligned && out.foot[i].event == StanceEvent::kStanceEnd;
  bool non_finite = false;
  if (healthy(feet_[i], full, non_finite)) {
    if (full) {
      good_state_[i] = feet_[i].state();
      good_P_[i] = feet_[i].filter().covariance();
    }
    return;
  }
  ++numeric_resets_[i];
  if (non_finite) ++non_finite_states_[i];
  feet_[i].restart_from(good_state_[i], good_P_[i]);
  corrector_.note_gap();
  out.numeric_reset[i] = true;
  out.foot[i].valid = false;
  out.foot[i].state = feet_[i].state();
}

template <typename T>
void NavPipeline<T>::stance_record(int i, Vec3<T>& offset_m, T& dyaw_rad) const {
  // Median of the last three stance starts per component: one stance's
  // heading can be off by a correction or a scuff (measured: 0.10 rad
  // against 0.00-0.06 around it, which a single record turned into a
  // lost restart). Fewer than three: the newest.
  const Vec3<T>* r = stance_offset_ring_[i];
  const T* dr = stance_dyaw_ring_[i];
  if (stance_records_[i] >= 3) {
    offset_m = Vec3<T>(median3(r[0].x(), r[1].x(), r[2].x()), median3(r[0].y(), r[1].y(), r[2].y()),
                       median3(r[0].z(), r[1].z(), r[2].z()));
    dyaw_rad = median3(dr[0], dr[1], dr[2]);
  } else {
    const uint32_t newest = stance_records_[i] - 1;
    offset_m = r[newest];
    dyaw_rad = dr[newest];
  }
}

template <typename T>
void NavPipeline<T>::place_beside_other(int i, const Vec3<T>& offset_m, T rel_dyaw_rad) {
  // Relative to the other foot where it last stood (a swinging foot is up to
  // 0.2 m higher and yaws), in its heading then.
  const int other = 1 - i;
  const T c = stance_c_[other], sn = stance_s_[other];
  const Vec3<T>& o = offset_m;
  NavState<T>& st = feet_[i].mutable_state();
  st.pos_n_m = stance_pos_[other] + Vec3<T>(c * o.x() - sn * o.y(), sn * o.x() + c * o.y(), o.z());
  const T dyaw = wrap_pi(stance_yaw_[other] + rel_dyaw_rad - yaw_of(st));
  st.q_nav_from_body = (quat_from_rotvec(Vec3<T>(T(0), T(0), dyaw)) * st.q_nav_from_body).normalized();
}

template <typename T>
void NavPipeline<T>::restart_across_gap(int i, bool other_ok, const Vec3<T>& other_start_m) {
  const int other = 1 - i;
  T dyaw = T(0);
  if (other_ok && have_rel_yaw_) {
    // This foot's heading: the other's at its last stance, plus their
    // offset at the last common stance.
    const T want = i == kLeftFoot ? stance_yaw_[other] + rel_yaw_left_right_ : stance_yaw_[other] - rel_yaw_left_right_;
    dyaw = wrap_pi(want - yaw_of(feet_[i].state()));
  }
  feet_[i].note_gap(other_ok ? Vec3<T>(feet_[other].state().pos_n_m - other_start_m) : Vec3<T>::Zero(), dyaw);
}

template <typename T>
void NavPipeline<T>::step_foot(int i, const PipelineInput<T>& input, PipelineOutput<T>& out) {
  const int other = 1 - i;
  const bool other_ok = config_.foot_present[other] && input.imu_valid[other] && !in_gap_[other];
  if (!input.imu_valid[i]) {
    if (!in_gap_[i]) {
      in_gap_[i] = true;
      screens_[i].note_outage();
      gap_other_start_m_[i] = other_ok ? feet_[other].state().pos_n_m : Vec3<T>::Zero();
      corrector_.note_gap();
    }
    out.foot[i].time_us = input.time_us;
    out.foot[i].valid = false;
    return;
  }
  const SampleVerdict verdict = screens_[i].apply(input.imu[i]);
  out.verdict[i] = verdict;
  if (!accepted(verdict)) {
    // Dropped, never integrated. A time out of order may be the first
    // sample after an outage: where the other foot was then, in case the
    // next sample confirms it (kAcceptedAfterGap).
    if ((verdict == SampleVerdict::kTimeJump || verdict == SampleVerdict::kTimeBackwards) && !time_gap_open_[i]) {
      time_gap_open_[i] = true;
      time_gap_other_start_m_[i] = other_ok ? feet_[other].state().pos_n_m : Vec3<T>::Zero();
    }
    out.foot[i].time_us = input.time_us;
    out.foot[i].valid = false;
    return;
  }
  if (in_gap_[i]) {
    in_gap_[i] = false;
    restart_across_gap(i, other_ok, gap_other_start_m_[i]);
  } else if (verdict == SampleVerdict::kAcceptedAfterGap) {
    restart_across_gap(i, other_ok, time_gap_other_start_m_[i]);
    feet_[i].note_time_rebase();
    corrector_.note_gap();
  }
  time_gap_open_[i] = false;
  out.foot[i] = input.still_override[i] < 0 ? feet_[i].step(input.imu[i])
                                             : feet_[i].step(input.imu[i], input.still_override[i] != 0);
}

template <typename T>
void NavPipeline<T>::relate_to_other(int i, PipelineOutput<T>& out) {
  const int other = 1 - i;
  const bool both = config_.foot_present[other] && out.foot[i].valid && out.foot[other].valid &&
                    out.foot[i].aligned && out.foot[other].aligned && !in_gap_[other] && !in_gap_[i];
  if (both && out.foot[i].restarted && stance_records_[i] > 0) {
    Vec3<T> o;
    T rec_dyaw;
    stance_record(i, o, rec_dyaw);
    place_beside_other(i, o, rec_dyaw);
    out.foot[i].state = feet_[i].state();
    corrector_.note_restart();
    return;
  }
  if (!both || out.foot[i].event != StanceEvent::kStanceStart || !have_stance_pos_[other]) return;
  const T c = stance_c_[other], sn = stance_s_[other];
  const Vec3<T> d = feet_[i].state().pos_n_m - stance_pos_[other];
  const bool corrected = config_.relpose.mode != CorrectionMode::kClassical && i == kLeftFoot;
  if (corrected && corrector_.searching() && have_locked_offset_ &&
      d.x() * d.x() + d.y() * d.y() > config_.relpose.max_feet_apart_m * config_.relpose.max_feet_apart_m) {
    // Lost beyond the search's reach (RelPoseConfig::max_feet_apart_m):
    // back where it stood relative to the other foot while locked.
    place_beside_other(i, locked_offset_m_, locked_dyaw_rad_);
    out.foot[i].state = feet_[i].state();
    corrector_.note_restart();
    ++feet_replaced_;
    return;
  }
  const uint32_t slot = stance_records_[i] % 3;
  stance_offset_ring_[i][slot] = Vec3<T>(c * d.x() + sn * d.y(), -sn * d.x() + c * d.y(), d.z());
  stance_dyaw_ring_[i][slot] = wrap_pi(yaw_of(feet_[i].state()) - stance_yaw_[other]);
  ++stance_records_[i];
  if (corrected && !corrector_.searching() && corrector_.merged() && stance_records_[i] >= 3) {
    stance_record(i, locked_offset_m_, locked_dyaw_rad_);  // medians, as the outage restart takes them
    have_locked_offset_ = true;
  }
}

template <typename T>
void NavPipeline<T>::note_stances(const PipelineOutput<T>& out) {
  for (int i = 0; i < kFootCount; ++i) {
    if (out.foot[i].valid && out.foot[i].in_stance && !in_gap_[i]) {
      stance_yaw_[i] = yaw_of(out.foot[i].state);
      heading_cs(out.foot[i].state, stance_c_[i], stance_s_[i]);
      stance_pos_[i] = out.foot[i].state.pos_n_m;
      have_stance_pos_[i] = true;
    }
  }
  if (out.foot[kLeftFoot].valid && out.foot[kRightFoot].valid && out.foot[kLeftFoot].in_stance &&
      out.foot[kRightFoot].in_stance) {
    rel_yaw_left_right_ = stance_yaw_[kLeftFoot] - stance_yaw_[kRightFoot];
    have_rel_yaw_ = true;
  }
}

template <typename T>
void NavPipeline<T>::correct(const PipelineInput<T>& input, bool mag_valid, PipelineOutput<T>& out) {
  // Both feet share the detector window, so their outputs lag by the same
  // delay; the magnetometer reading is delayed to match.
  const int d = feet_[kRightFoot].delay();
  const int len = d + 1;
  mag_fifo_[mag_head_] = input.mag_uT;
  mag_valid_fifo_[mag_head_] = mag_valid;
  mag_age_fifo_[mag_head_] = input.mag_age_us;
  mag_head_ = (mag_head_ + 1) % len;
  const int idx = mag_head_;  // oldest of the last len entries
  out.fit_ran = corrector_.step(feet_[kLeftFoot], feet_[kRightFoot], out.foot[kLeftFoot], out.foot[kRightFoot],
                                mag_fifo_[idx], mag_valid_fifo_[idx], mag_age_fifo_[idx], &out.fit);
  if (out.fit_ran) {
    out.foot[kLeftFoot].state = feet_[kLeftFoot].state();
    out.foot[kRightFoot].state = feet_[kRightFoot].state();
  }
}

template <typename T>
PipelineOutput<T> NavPipeline<T>::step(const PipelineInput<T>& input) {
  PipelineOutput<T> out;
  out.time_us = input.time_us;
  bool mag_valid = input.mag_valid;
  if (mag_valid && config_.foot_present[kRightFoot]) {
    mag_valid = screens_[kRightFoot].apply_mag(input.mag_uT);
    out.mag_rejected = !mag_valid;
  }
  for (int i = 0; i < kFootCount; ++i)
    if (config_.foot_present[i]) step_foot(i, input, out);
  for (int i = 0; i < kFootCount; ++i) relate_to_other(i, out);
  note_stances(out);
  if (config_.foot_present[kLeftFoot] && config_.foot_present[kRightFoot] &&
      config_.relpose.mode != CorrectionMode::kClassical)
    correct(input, mag_valid, out);
  for (int i = 0; i < kFootCount; ++i)
    if (config_.foot_present[i]) guard(i, out);
  return out;
}

template class NavPipeline<float>;
template class NavPipeline<double>;

}  // namespace magstride
