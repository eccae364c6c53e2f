// How the magnet fit enters the navigation of the two feet.
//
// Shared frame (FrameMerge): both feet navigate in the right foot's frame,
// the left foot placed there at donning.
//
// Segments (StanceBuffers, ReadingInstant): while the right (magnetometer)
// foot stands, every magnetometer sample is buffered with both feet's poses
// at the reading's instant; at its stance end the fit runs (METHOD.md step 3:
// at the end of the non-magnet foot's zero-velocity phase the magnet foot is
// corrected). Step 4, the opposite case: while the left (magnet) foot
// stands, the magnetometer swings past it; at the left stance end the same
// fit (its ambient now R_s' e + o, SegmentKind::kSensorMoving) corrects the
// magnetometer foot relative to the magnet foot. With both, each swing is
// bracketed by a fit against the standing foot, so a foot's swing error is
// measured and removed instead of only the difference of the two feet's
// errors (docs/relpose-fit.md, "Step 4").
//
// Search (SegmentSearch, LockTracker): while the lock is lost, a segment's
// fit is searched from a pattern of starts.
//
// Modes (the correction's application):
//   patent, chain  PatentCorrection: the corrected foot is moved by T_c and
//                  turned by C_c's heading (about the segment's first magnet
//                  position), as the document writes it; chain also runs
//                  step 4 and shares each fit's heading by both feet;
//   fused          FusedCorrection: T_c/C_c with the fit's covariance is a
//                  measurement of the difference of the two feet's pose
//                  errors, gated by a chi-square test on the innovation.
//
// Scheduling (DeferredFit): a fit costs ~100x a navigation step, so the
// firmware cannot run it inside the fixed-rate step without making samples
// late. With apply_delay_samples > 0 the segment is handed over at the
// stance end, the fit runs wherever the caller chooses (run_pending_fit())
// and its correction is due a fixed number of steps after the stance end, so
// the result does not depend on where or how fast the fit ran.
//
// Landing: a correction turns each foot about where it is when it lands
// (the heading error the fit measured has turned the foot's travel since the
// segment ended as well). With fit_clone (fused, step 3) the fit is a
// measurement of the magnet foot's pose at the segment's strongest reading,
// cloned then (PoseClone): the ZUPTs between that reading and the landing
// have corrected part of the same error, and the clone's cross-covariance
// says how much, so the result no longer depends on when it lands.
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/nav/foot_navigator.h"
#include "common/relpose/relpose_config.h"
#include "common/relpose/relpose_deferred_fit.h"
#include "common/relpose/relpose_fit.h"
#include "common/relpose/relpose_fit_job.h"
#include "common/relpose/relpose_frame_merge.h"
#include "common/relpose/relpose_fused_correction.h"
#include "common/relpose/relpose_lock.h"
#include "common/relpose/relpose_patent_correction.h"
#include "common/relpose/relpose_reading_instant.h"
#include "common/relpose/relpose_search.h"
#include "common/relpose/relpose_stance_buffers.h"

namespace magstride {

struct RelPoseCounters {
  uint32_t fits = 0, applied = 0, rejected_fit = 0, rejected_gate = 0, rejected_size = 0;
  uint32_t late = 0;  // deferred fits not finished by their apply step (dropped)
  uint32_t busy = 0;  // segments dropped because the previous fit was still running
  uint32_t searched = 0;  // segments searched after an outage (several fits each)
  uint32_t swing_fits = 0, swing_applied = 0;  // step 4's share of fits / applied
  uint32_t by_status[kFitStatusCount] = {};  // indexed by FitStatus
};

template <typename T>
class RelPoseCorrector {
 public:
  explicit RelPoseCorrector(const RelPoseConfig<T>& config);

  // Called once per pipeline step with both feet's outputs for the same
  // sample and that sample's magnetometer reading (valid false if none).
  // May change either foot's state. Returns true when a fit's result was
  // written to result (if not null): a fit ran, or a deferred one landed.
  // mag_age_us: how long before the outputs' instant the reading was taken
  // (PipelineInput::mag_age_us); both feet's poses are interpolated back to
  // it between the previous step's and this step's states.
  bool step(FootNavigator<T>& left, FootNavigator<T>& right, const FootOutput<T>& out_left,
            const FootOutput<T>& out_right, const Vec3<T>& mag_uT, bool mag_valid, int32_t mag_age_us,
            RelPoseFitResult<T>* result);

  // The deferred fit (apply_delay_samples > 0): true if one was waiting and
  // has now been computed. Safe to call from a context that step() preempts
  // (single core): it touches only the handed-over segment and the result.
  bool run_pending_fit() { return deferred_.run(search_); }
  bool fit_pending() const { return deferred_.queued(); }

  // A foot lost its IMU: the next few fits may move it by up to
  // reacquire_correction_m (the size gate would refuse what the gap did),
  // and the segments are searched until a fit lands. The same window opens
  // after the frames are merged.
  void note_gap() {
    lock_.note_gap();
    note_restart();
  }
  // The magnet foot restarted after its outage (FootOutput::restarted). The
  // segments being collected are dropped and a deferred correction still
  // due is cancelled: they hold the magnet foot's poses from before the
  // outage, which the restart does not continue (applied after it, such a
  // correction moves the foot by a stale lever, and its covariance then
  // gates the right fits out).
  void note_restart() {
    lock_.note_restart();
    clone_.forget();
    reading_.forget();
    fused_.cancel_other_share();
    buffers_.clear();
    deferred_.cancel();
  }
  bool searching() const { return lock_.searching(); }

  bool merged() const { return merge_.merged(); }
  const RelPoseCounters& counters() const { return counters_; }

  // SegmentSearch::heading_start_T_c.
  static Vec3<T> heading_start_T_c(const Vec3<T>& anchor_m, const Vec3<T>& pivot_m, T yaw_rad) {
    return SegmentSearch<T>::heading_start_T_c(anchor_m, pivot_m, yaw_rad);
  }

 private:
  // What became of a fit's correction.
  enum class Outcome : uint8_t { kApplied, kFitRejected, kTooLarge, kGated };

  // The step at the reading's instant, back_fraction of the way back to the
  // previous step (ReadingInstant).
  bool step_at(FootNavigator<T>& left, FootNavigator<T>& right, const FootOutput<T>& out_left,
               const FootOutput<T>& out_right, const Vec3<T>& mag_uT, bool mag_valid, T back_fraction,
               RelPoseFitResult<T>* result);
  // apply_delay_samples > 0: the due correction lands, the ended segment
  // (or nullptr) is handed over.
  bool step_deferred(FootNavigator<T>& left, FootNavigator<T>& right, SegmentBuffer<T>* ended,
                     RelPoseFitResult<T>* result);
  // The ended segment's fit, at the stance end, with what its correction needs.
  FitJob<T> make_job(const FootNavigator<T>& left, const FootNavigator<T>& right, const SegmentBuffer<T>& ended);
  // The deferred fit's due step: its correction lands if the fit is done
  // (true), else it is counted late.
  bool land_deferred(FootNavigator<T>& left, FootNavigator<T>& right, RelPoseFitResult<T>* result);
  // A fit's result: gated by its status and size, applied, counted; the
  // lock follows it.
  void finish(FootNavigator<T>& left, FootNavigator<T>& right, const FitJob<T>& job, const RelPoseFitResult<T>& r,
              RelPoseFitResult<T>* result);
  Outcome judge_and_apply(FootNavigator<T>& left, FootNavigator<T>& right, const FitJob<T>& job,
                          const RelPoseFitResult<T>& r);
  void count(const FitJob<T>& job, const RelPoseFitResult<T>& r, Outcome outcome);

  RelPoseConfig<T> config_;  // the parts below keep a reference to it
  FrameMerge<T> merge_;
  ReadingInstant<T> reading_;
  StanceBuffers<T> buffers_;
  SegmentSearch<T> search_;
  LockTracker<T> lock_;
  DeferredFit<T> deferred_;
  PatentCorrection<T> patent_;
  FusedCorrection<T> fused_;
  // fit_clone: the magnet foot's pose is cloned at the step-3 segment's
  // strongest reading; the clone stays reserved for that segment's fit
  // until it lands.
  struct CloneTracker {
    T peak_uT = T(-1);        // the strongest reading of the segment so far
    bool in_segment = false;  // the filter's clone is this segment's
    bool reserved = false;    // ... or an ended segment's, not landed yet
    Vec3<T> left_m = Vec3<T>::Zero();
    void forget() { peak_uT = T(-1), in_segment = false, reserved = false; }
  } clone_;
  // A reading of a step-3 segment: cloned if it is the strongest yet.
  void clone_if_peak(FootNavigator<T>& left, const Vec3<T>& mag_uT);
  // The clone's segment ended: it is reserved for its fit (job).
  void reserve_clone(FitJob<T>& job);
  RelPoseCounters counters_;
};

extern template class RelPoseCorrector<float>;
extern template class RelPoseCorrector<double>;

}  // namespace magstride
