#include "common/pipeline/nav_pipeline.h"

#include <cmath>

namespace magstride {

namespace {
template <typename T>
T yaw_of(const NavState<T>& s) {
  const Mat3<T> C = s.q_nav_from_body.toRotationMatrix();
  return atan2_det(C(1, 0), C(0, 0));
}
}  // namespace

template <typename T>
NavPipeline<T>::NavPipeline(const PipelineConfig<T>& config)
    : config_(config),
      feet_{FootNavigator<T>(config.foot[kLeftFoot]), FootNavigator<T>(config.foot[kRightFoot])},
      corrector_(config.relpose) {}

template <typename T>
PipelineOutput<T> NavPipeline<T>::step(const PipelineInput<T>& input) {
  PipelineOutput<T> out;
  out.time_us = input.time_us;
  for (int i = 0; i < kFootCount; ++i) {
    if (!config_.foot_present[i]) continue;
    const int other = 1 - i;
    const bool other_ok = config_.foot_present[other] && input.imu_valid[other] && !in_gap_[other];
    if (!input.imu_valid[i]) {
      if (!in_gap_[i]) {
        in_gap_[i] = true;
        gap_other_start_m_[i] = other_ok ? feet_[other].state().pos_n_m : Vec3<T>::Zero();
        corrector_.note_gap();
      }
      out.foot[i].time_us = input.time_us;
      out.foot[i].valid = false;
      continue;
    }
    if (in_gap_[i]) {
      in_gap_[i] = false;
      T dyaw = T(0);
      if (other_ok && have_rel_yaw_) {
        // This foot's heading: the other's at its last stance, plus their
        // offset at the last common stance.
        const T want = i == kLeftFoot ? stance_yaw_[other] + rel_yaw_left_right_ : stance_yaw_[other] - rel_yaw_left_right_;
        dyaw = std::remainder(want - yaw_of(feet_[i].state()), T(2.0 * 3.14159265358979323846));
      }
      feet_[i].note_gap(other_ok ? Vec3<T>(feet_[other].state().pos_n_m - gap_other_start_m_[i]) : Vec3<T>::Zero(), dyaw);
    }
    out.foot[i] = input.still_override[i] < 0 ? feet_[i].step(input.imu[i])
                                               : feet_[i].step(input.imu[i], input.still_override[i] != 0);
  }
  for (int i = 0; i < kFootCount; ++i)
    if (out.foot[i].valid && out.foot[i].in_stance && !in_gap_[i]) stance_yaw_[i] = yaw_of(out.foot[i].state);
  if (out.foot[kLeftFoot].valid && out.foot[kRightFoot].valid && out.foot[kLeftFoot].in_stance &&
      out.foot[kRightFoot].in_stance) {
    rel_yaw_left_right_ = stance_yaw_[kLeftFoot] - stance_yaw_[kRightFoot];
    have_rel_yaw_ = true;
  }
  if (config_.foot_present[kLeftFoot] && config_.foot_present[kRightFoot] &&
      config_.relpose.mode != CorrectionMode::kClassical) {
    // Both feet share the detector window, so their outputs lag by the same
    // delay; the magnetometer reading is delayed to match.
    const int d = feet_[kRightFoot].delay();
    const int len = d + 1;
    mag_fifo_[mag_head_] = input.mag_uT;
    mag_valid_fifo_[mag_head_] = input.mag_valid;
    mag_head_ = (mag_head_ + 1) % len;
    const int idx = mag_head_;  // oldest of the last len entries
    out.fit_ran = corrector_.step(feet_[kLeftFoot], feet_[kRightFoot], out.foot[kLeftFoot],
                                  out.foot[kRightFoot], mag_fifo_[idx], mag_valid_fifo_[idx], &out.fit);
    if (out.fit_ran) out.foot[kLeftFoot].state = feet_[kLeftFoot].state();
  }
  return out;
}

template class NavPipeline<float>;
template class NavPipeline<double>;

}  // namespace magstride
