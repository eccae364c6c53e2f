// What travels with a segment from its stance end to its correction, when
// the fit runs at once and when it is handed over (DeferredFit).
#pragma once

#include "common/eigen.h"
#include "common/relpose/relpose_fit.h"

namespace magstride {

// Both feet's positions at a stance end: the correction's rotation acts
// about where the feet were when the fit's segment ended.
template <typename T>
struct FeetPositions {
  Vec3<T> left_m = Vec3<T>::Zero();
  Vec3<T> right_m = Vec3<T>::Zero();
};

template <typename T>
struct FitJob {
  SegmentKind kind = SegmentKind::kSensorStill;
  bool search = false;               // searched (SegmentSearch) as well as fitted
  bool acquisition = false;          // ... from the donning guess (LockTracker::acquiring)
  int search_cursor = 0;             // where in the search pattern its starts begin
  Vec3<T> anchor_m = Vec3<T>::Zero();  // the magnet where the lock last held
  T heading_reach_m = T(0);          // SegmentSearch::heading_reach_m at the stance end
  FeetPositions<T> feet;
  // fit_clone: the magnet foot's pose was cloned at the segment's strongest
  // reading (ErrorStateFilter::clone_pose), where it stood then.
  bool clone = false;
  Vec3<T> clone_left_m = Vec3<T>::Zero();
};

}  // namespace magstride
