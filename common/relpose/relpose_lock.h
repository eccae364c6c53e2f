// Whether the magnet fits hold the feet's relative pose (the lock), and
// what that allows: how large a correction may be, and when a segment is
// searched. The lock follows the magnet foot's (step 3) fits only: step 4
// is not run while searching, and its corrections are of the other foot.
#pragma once

#include "common/eigen.h"
#include "common/nav/foot_navigator.h"
#include "common/relpose/relpose_config.h"

namespace magstride {

template <typename T>
class LockTracker {
 public:
  explicit LockTracker(const RelPoseConfig<T>& config) : config_(config) {}

  // The frames were merged at donning: the anchor is the magnet there. The
  // donning pose is a guess: the first fits may move the foot further than
  // one step's drift (measured: seed 962 of straight59 lost lock for the
  // whole walk when its first, 12 cm correction met the 10 cm gate).
  void note_merge(const FootNavigator<T>& left);
  // A foot lost its IMU: the next fits may move it by up to
  // reacquire_correction_m (the size gate would refuse what the gap did),
  // and the segments are searched until a fit lands.
  void note_gap() {
    reacquire_fits_ = kReacquireFits;
    searching_ = true;
    acquiring_ = false;
    note_restart();
  }
  // A foot restarted: the anchor is taken again at the next step, once the
  // pipeline has placed the foot.
  void note_restart() { anchor_stale_ = true; }
  void refresh_anchor(const FootNavigator<T>& left);
  // How far the next fit's correction may move its foot: max_correction_m,
  // reacquire_correction_m in the window after a gap or the merge, the
  // search's reach (search_reach_m) beyond that when searched. The fit
  // counts against the window.
  T take_correction_limit_m(bool searched, T search_reach_m);
  // A step-3 fit landed or not: a landed one ends the search and moves the
  // anchor; search_after_failures in a row that did not start one.
  void note_step3_fit(bool landed, const FootNavigator<T>& left);

  bool searching() const { return searching_; }
  // Searching from the donning guess (the merge), no fit landed yet: the
  // magnet foot's position is known to the guess's sigma, not to a stride.
  bool acquiring() const { return acquiring_; }
  // The magnet where the lock last held: the heading starts' pivot.
  const Vec3<T>& anchor_m() const { return anchor_m_; }

 private:
  static constexpr int kReacquireFits = 3;

  const RelPoseConfig<T>& config_;
  bool searching_ = false;  // after an outage or a lost lock, until a fit lands
  bool acquiring_ = false;
  int failures_in_row_ = 0;
  int reacquire_fits_ = 0;
  Vec3<T> anchor_m_ = Vec3<T>::Zero();
  bool anchor_stale_ = false;
};

extern template class LockTracker<float>;
extern template class LockTracker<double>;

}  // namespace magstride
