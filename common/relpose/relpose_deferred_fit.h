// The deferred fit (apply_delay_samples > 0). A fit costs ~100x a navigation
// step, so the firmware runs it outside the fixed-rate step: at the stance
// end the segment is handed over (a copy into this buffer), the fit runs
// wherever the caller chooses (run(): a lower-priority context on the MCU;
// inside the step when fit_in_step, offline), and its correction is due
// exactly apply_delay_samples steps after the stance end (a searched
// segment's: search_delay_factor times that, or at the next segment's end if
// sooner). The result is the same wherever and however fast the fit ran, as
// long as it finished in time; one that did not is dropped (late).
#pragma once

#include <atomic>
#include <cstdint>

#include "common/relpose/relpose_config.h"
#include "common/relpose/relpose_fit.h"
#include "common/relpose/relpose_fit_job.h"
#include "common/relpose/relpose_search.h"

namespace magstride {

template <typename T>
class DeferredFit {
 public:
  explicit DeferredFit(const RelPoseConfig<T>& config) : config_(config) {}

  // Step context, in this order each step.
  // Counts the pending correction's delay down: true when it is due now (or
  // earlier, a searched one, at the next segment's end: the next segment
  // would otherwise be dropped as busy).
  bool due(bool segment_ended);
  // The due fit's result, nullptr if it has not finished (then dropped as
  // late: its buffer frees when it is done). Either way nothing is due after.
  const RelPoseFitResult<T>* take_due();
  // Frees the buffer of a result that landed or came too late.
  void release_finished() {
    if (due_in_ < 0 && handoff_.load(std::memory_order_acquire) == Handoff::kDone) {
      handoff_.store(Handoff::kIdle, std::memory_order_release);
    }
  }
  // A new segment can be handed over: nothing queued, running or due.
  bool can_queue() const { return handoff_.load(std::memory_order_acquire) == Handoff::kIdle && due_in_ <= 0; }
  void queue(const SegmentBuffer<T>& seg, const FitJob<T>& job);
  // A restart: the correction due is not applied (a running fit finishes
  // into nothing and is dropped as late).
  void cancel() { due_in_ = -1; }
  const FitJob<T>& job() const { return job_; }

  // Any context that step() preempts (single core): true if a fit was
  // waiting and has now been computed. Touches only the handed-over segment
  // and the result.
  bool run(const SegmentSearch<T>& search);
  bool queued() const { return handoff_.load(std::memory_order_acquire) == Handoff::kQueued; }

 private:
  // Written by the step context only while kIdle, by run() only while kQueued.
  enum class Handoff : uint8_t { kIdle = 0, kQueued = 1, kDone = 2 };
  static_assert(std::atomic<Handoff>::is_always_lock_free, "the hand-off must not take a lock");

  const RelPoseConfig<T>& config_;
  SegmentBuffer<T> segment_;
  FitJob<T> job_;
  RelPoseFitResult<T> result_;
  std::atomic<Handoff> handoff_{Handoff::kIdle};
  int32_t due_in_ = -1;  // steps until the correction is due; -1 none
};

extern template class DeferredFit<float>;
extern template class DeferredFit<double>;

}  // namespace magstride
