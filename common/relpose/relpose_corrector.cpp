#include "common/relpose/relpose_corrector.h"

#include "common/relpose/relpose_correction_geometry.h"

namespace magstride {

template <typename T>
RelPoseCorrector<T>::RelPoseCorrector(const RelPoseConfig<T>& config)
    : config_(config),
      merge_(config_),
      reading_(config_),
      search_(config_),
      lock_(config_),
      deferred_(config_),
      patent_(config_),
      fused_(config_) {}

template <typename T>
bool RelPoseCorrector<T>::step(FootNavigator<T>& left, FootNavigator<T>& right, const FootOutput<T>& oL,
                               const FootOutput<T>& oR, const Vec3<T>& mag_uT, bool mag_valid, int32_t mag_age_us,
                               RelPoseFitResult<T>* result) {
  if (config_.mode == CorrectionMode::kClassical || !oL.valid || !oR.valid) {
    reading_.forget();
    return false;
  }
  NavState<T> before;
  const int shared = fused_.apply_other_share(left, right, before);
  if (shared >= 0) reading_.follow(shared, before, (shared == 0 ? left : right).state());
  const T back = reading_.back_fraction(oR.time_us, mag_age_us);
  const bool ran = step_at(left, right, oL, oR, mag_uT, mag_valid, back, result);
  reading_.record(oR.time_us, left.state(), right.state());
  return ran;
}

template <typename T>
bool RelPoseCorrector<T>::step_at(FootNavigator<T>& left, FootNavigator<T>& right, const FootOutput<T>& oL,
                                  const FootOutput<T>& oR, const Vec3<T>& mag_uT, bool mag_valid, T back,
                                  RelPoseFitResult<T>* result) {
  if (!merge_.merged()) {
    if (merge_.try_merge(left, right, oL, oR)) lock_.note_merge(left);
    return false;
  }
  lock_.refresh_anchor(left);
  // Step 4 is not run while searching: the lock is unknown then.
  const bool swing = (config_.sensor_swing_fits || config_.mode == CorrectionMode::kChain) && !lock_.searching();
  if (oR.event == StanceEvent::kStanceStart && !clone_.reserved) {
    if (clone_.in_segment) left.mutable_filter().drop_clone();
    clone_.forget();
  }
  SegmentBuffer<T>* ended = buffers_.step(oL, oR, mag_valid, swing, [&]() {
    if (oR.in_stance) clone_if_peak(left, mag_uT);
    return reading_.sample(left.state(), right.state(), back, mag_uT);
  });
  if (config_.apply_delay_samples > 0) return step_deferred(left, right, ended, result);
  if (!ended) return false;
  const FitJob<T> job = make_job(left, right, *ended);
  const RelPoseFitResult<T> r = search_.run(*ended, job.search, job.search_cursor, job.anchor_m);
  ended->clear();
  finish(left, right, job, r, result);
  return true;
}

template <typename T>
bool RelPoseCorrector<T>::step_deferred(FootNavigator<T>& left, FootNavigator<T>& right, SegmentBuffer<T>* ended,
                                        RelPoseFitResult<T>* result) {
  const bool ran = deferred_.due(ended != nullptr) && land_deferred(left, right, result);
  deferred_.release_finished();
  if (!ended) return ran;
  if (!deferred_.can_queue()) {
    ++counters_.busy;
    ended->clear();
    return ran;
  }
  deferred_.queue(*ended, make_job(left, right, *ended));
  ended->clear();
  if (config_.fit_in_step) run_pending_fit();
  return ran;
}

template <typename T>
FitJob<T> RelPoseCorrector<T>::make_job(const FootNavigator<T>& left, const FootNavigator<T>& right,
                                        const SegmentBuffer<T>& ended) {
  FitJob<T> job;
  job.kind = ended.kind();
  job.search = ended.kind() == SegmentKind::kSensorStill && lock_.searching();
  job.search_cursor = job.search ? search_.take_cursor() : 0;
  job.acquisition = job.search && lock_.acquiring();
  job.anchor_m = lock_.anchor_m();
  job.heading_reach_m = search_.heading_reach_m(
      CorrectionGeometry<T>::magnet_pos_m(left, config_.magnet_pos_left_body_m), lock_.anchor_m());
  job.feet.left_m = left.state().pos_n_m;
  job.feet.right_m = right.state().pos_n_m;
  if (ended.kind() == SegmentKind::kSensorStill) reserve_clone(job);
  return job;
}

template <typename T>
void RelPoseCorrector<T>::clone_if_peak(FootNavigator<T>& left, const Vec3<T>& mag_uT) {
  if (!config_.fit_clone || config_.mode != CorrectionMode::kFused || clone_.reserved) return;
  const T b_uT = mag_uT.norm();
  if (b_uT <= clone_.peak_uT) return;
  left.mutable_filter().clone_pose();
  clone_.peak_uT = b_uT;
  clone_.in_segment = true;
  clone_.left_m = left.state().pos_n_m;
}

template <typename T>
void RelPoseCorrector<T>::reserve_clone(FitJob<T>& job) {
  job.clone = clone_.in_segment;
  job.clone_left_m = clone_.left_m;
  clone_.reserved = clone_.in_segment;
  clone_.in_segment = false;
  clone_.peak_uT = T(-1);
}

template <typename T>
bool RelPoseCorrector<T>::land_deferred(FootNavigator<T>& left, FootNavigator<T>& right,
                                        RelPoseFitResult<T>* result) {
  const RelPoseFitResult<T>* r = deferred_.take_due();
  if (!r) {
    ++counters_.late;
    if (deferred_.job().clone) {
      left.mutable_filter().drop_clone();
      clone_.reserved = false;
    }
    return false;
  }
  finish(left, right, deferred_.job(), *r, result);
  return true;
}

template <typename T>
void RelPoseCorrector<T>::finish(FootNavigator<T>& left, FootNavigator<T>& right, const FitJob<T>& job,
                                 const RelPoseFitResult<T>& r, RelPoseFitResult<T>* result) {
  // The correction turns each foot about where it is now, not where it was
  // at the stance end: the heading error the fit measured has turned the
  // foot's travel since as well (equal when the fit lands at once).
  FitJob<T> landing = job;
  landing.feet.left_m = left.state().pos_n_m;
  landing.feet.right_m = right.state().pos_n_m;
  const Outcome outcome = judge_and_apply(left, right, landing, r);
  if (job.clone) {
    // Landed or not, the clone was this fit's only.
    left.mutable_filter().drop_clone();
    clone_.reserved = false;
  }
  count(job, r, outcome);
  if (result) *result = r;
  if (job.kind == SegmentKind::kSensorStill) lock_.note_step3_fit(outcome == Outcome::kApplied, left);
}

template <typename T>
typename RelPoseCorrector<T>::Outcome RelPoseCorrector<T>::judge_and_apply(FootNavigator<T>& left,
                                                                           FootNavigator<T>& right,
                                                                           const FitJob<T>& job,
                                                                           const RelPoseFitResult<T>& r) {
  // Every fit, passed or not, counts against the reacquire window, once its
  // own limit is taken.
  const T search_reach = search_.reach_m();
  const T reach = !job.search ? T(0) : job.heading_reach_m > search_reach ? job.heading_reach_m : search_reach;
  const T limit = lock_.take_correction_limit_m(job.search, reach);
  if (r.status != FitStatus::kOk) return Outcome::kFitRejected;
  if (CorrectionGeometry<T>::correction_move(job.kind, r, job.feet).norm() > limit ||
      r.rot_c_rad.norm() > config_.max_correction_rad) {
    return Outcome::kTooLarge;
  }
  const bool step4 = CorrectionGeometry<T>::moves_sensor_foot(job.kind);
  if (config_.mode == CorrectionMode::kPatent || config_.mode == CorrectionMode::kChain) {
    patent_.apply(step4 ? right : left, step4 ? left : right, step4, r, step4 ? job.feet.right_m : job.feet.left_m);
    return Outcome::kApplied;
  }
  // An acquisition's foot is where the donning guess puts it (its filter's
  // own sigma): its position variance is not opened to the search's reach.
  const bool opened = job.search && !job.acquisition;
  return fused_.apply(left, right, step4, r, job.feet, opened, reach, job.clone ? &job.clone_left_m : nullptr)
             ? Outcome::kApplied
             : Outcome::kGated;
}

template <typename T>
void RelPoseCorrector<T>::count(const FitJob<T>& job, const RelPoseFitResult<T>& r, Outcome outcome) {
  const bool step4 = CorrectionGeometry<T>::moves_sensor_foot(job.kind);
  ++counters_.fits;
  if (step4) ++counters_.swing_fits;
  if (job.search) ++counters_.searched;
  const int status = static_cast<int>(r.status);
  if (status < kFitStatusCount) ++counters_.by_status[status];
  switch (outcome) {
    case Outcome::kApplied:
      ++counters_.applied;
      if (step4) ++counters_.swing_applied;
      break;
    case Outcome::kFitRejected:
      ++counters_.rejected_fit;
      break;
    case Outcome::kTooLarge:
      ++counters_.rejected_size;
      break;
    case Outcome::kGated:
      ++counters_.rejected_gate;
      break;
  }
}

template class RelPoseCorrector<float>;
template class RelPoseCorrector<double>;

}  // namespace magstride
