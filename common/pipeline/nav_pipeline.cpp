#include "common/pipeline/nav_pipeline.h"

namespace magstride {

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
    out.foot[i] = input.still_override[i] < 0 ? feet_[i].step(input.imu[i])
                                               : feet_[i].step(input.imu[i], input.still_override[i] != 0);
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
