#include "common/relpose/relpose_lock.h"

#include "common/relpose/relpose_correction_geometry.h"

namespace magstride {

template <typename T>
void LockTracker<T>::note_merge(const FootNavigator<T>& left) {
  anchor_m_ = CorrectionGeometry<T>::magnet_pos_m(left, config_.magnet_pos_left_body_m);
  anchor_stale_ = false;
  reacquire_fits_ = kReacquireFits;
  // Acquisition is a search from the donning guess: a first fit that has not
  // converged (the feet's relative heading 0.13-0.17 rad off the guess) is
  // refined from its end at once, before the magnet foot's track turns away
  // from where the magnet is (tools/acquisition: never-locking walks 5 -> 2
  // of 1000).
  searching_ = true;
  acquiring_ = true;
}

template <typename T>
void LockTracker<T>::refresh_anchor(const FootNavigator<T>& left) {
  if (!anchor_stale_) return;
  anchor_m_ = CorrectionGeometry<T>::magnet_pos_m(left, config_.magnet_pos_left_body_m);
  anchor_stale_ = false;
}

template <typename T>
T LockTracker<T>::take_correction_limit_m(bool searched, T search_reach_m) {
  T limit = reacquire_fits_ > 0 ? config_.reacquire_correction_m : config_.max_correction_m;
  if (searched) limit = search_reach_m + config_.max_correction_m;
  if (reacquire_fits_ > 0) --reacquire_fits_;
  return limit;
}

template <typename T>
void LockTracker<T>::note_step3_fit(bool landed, const FootNavigator<T>& left) {
  if (landed) {
    searching_ = false;
    acquiring_ = false;
    failures_in_row_ = 0;
    anchor_m_ = CorrectionGeometry<T>::magnet_pos_m(left, config_.magnet_pos_left_body_m);
  } else if (++failures_in_row_ >= config_.search_after_failures) {
    // Lock lost (a stuck sensor, a slip, a gap's restart) or never found (a
    // donning guess too far off).
    searching_ = true;
  }
}

template class LockTracker<float>;
template class LockTracker<double>;

}  // namespace magstride
