#include "common/pipeline/nav_pipeline.h"

namespace magstride {

template <typename T>
NavPipeline<T>::NavPipeline(const PipelineConfig<T>& config)
    : config_(config),
      feet_{FootNavigator<T>(config.foot[kLeftFoot]), FootNavigator<T>(config.foot[kRightFoot])} {}

template <typename T>
PipelineOutput<T> NavPipeline<T>::step(const PipelineInput<T>& input) {
  PipelineOutput<T> out;
  out.time_us = input.time_us;
  for (int i = 0; i < kFootCount; ++i) {
    if (!config_.foot_present[i]) continue;
    out.foot[i] = input.still_override[i] < 0 ? feet_[i].step(input.imu[i])
                                               : feet_[i].step(input.imu[i], input.still_override[i] != 0);
  }
  return out;
}

template class NavPipeline<float>;
template class NavPipeline<double>;

}  // namespace magstride
