#include "common/relpose/relpose_deferred_fit.h"

namespace magstride {

template <typename T>
bool DeferredFit<T>::due(bool segment_ended) {
  if (due_in_ > 0 && --due_in_ == 0) return true;
  return segment_ended && due_in_ > 0 && job_.search;
}

template <typename T>
const RelPoseFitResult<T>* DeferredFit<T>::take_due() {
  due_in_ = -1;
  if (handoff_.load(std::memory_order_acquire) != Handoff::kDone) return nullptr;
  return &result_;
}

template <typename T>
void DeferredFit<T>::queue(const SegmentBuffer<T>& seg, const FitJob<T>& job) {
  segment_ = seg;
  job_ = job;
  const int factor = job.search && config_.search_delay_factor > 1 ? config_.search_delay_factor : 1;
  due_in_ = config_.apply_delay_samples * factor;
  handoff_.store(Handoff::kQueued, std::memory_order_release);
}

template <typename T>
bool DeferredFit<T>::run(const SegmentSearch<T>& search) {
  if (handoff_.load(std::memory_order_acquire) != Handoff::kQueued) return false;
  result_ = search.run(segment_, job_.search, job_.search_cursor, job_.anchor_m);
  handoff_.store(Handoff::kDone, std::memory_order_release);
  return true;
}

template class DeferredFit<float>;
template class DeferredFit<double>;

}  // namespace magstride
