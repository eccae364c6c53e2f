// The fit of a segment, searched when the lock is lost: besides the usual
// fit, search_starts_per_segment starts from a fixed pattern (along the
// magnet foot's travel in the segment, across it, turned about the anchor),
// each search_coarse_iterations steps; the lowest-rms end of those that
// converged or nearly did is refined by one full fit (RelPoseConfig's
// search_* settings).
#pragma once

#include <cmath>
#include <cstdint>

#include "common/eigen.h"
#include "common/relpose/relpose_config.h"
#include "common/relpose/relpose_fit.h"

namespace magstride {

// Which way a search start moves the fit's initial correction.
enum class SearchKind : uint8_t {
  kAlong = 0,    // T_c along the magnet foot's travel: where a stride's error lies
  kAcross = 1,   // T_c across it
  kHeading = 2,  // C_c turned, T_c to match, about the anchor: a heading error since the lock
};

template <typename T>
struct SearchStart {
  SearchKind kind = SearchKind::kAlong;
  int rank = 1;  // 1..: how many steps (search_step_m, search_heading_step_rad)
  T sign = T(1);
};

template <typename T>
class SegmentSearch {
 public:
  explicit SegmentSearch(const RelPoseConfig<T>& config);

  // The fit of seg; when search and it did not pass, the search from the
  // pattern's entry cursor on (anchor_m: the magnet where the lock last held,
  // the heading starts' pivot). Any context: reads only its arguments.
  RelPoseFitResult<T> run(const SegmentBuffer<T>& seg, bool search, int cursor, const Vec3<T>& anchor_m) const;
  // Where the next searched segment starts in the pattern (step context).
  int take_cursor() {
    const int c = cursor_;
    const int n = pattern_size();
    if (n > 0) cursor_ = (cursor_ + config_.search_starts_per_segment) % n;
    return c;
  }
  // How far along the travel the search reaches.
  T reach_m() const { return T(config_.search_steps) * config_.search_step_m; }
  // How far a heading start may move the magnet foot standing at foot_m: the
  // largest turn's lever from the anchor, at most search_heading_max_reach_m.
  T heading_reach_m(const Vec3<T>& foot_m, const Vec3<T>& anchor_m) const {
    const T dx = foot_m.x() - anchor_m.x(), dy = foot_m.y() - anchor_m.y();
    const T r = T(config_.search_heading_steps) * config_.search_heading_step_rad * std::sqrt(dx * dx + dy * dy);
    return r < config_.search_heading_max_reach_m ? r : config_.search_heading_max_reach_m;
  }
  // The T_c that starts a fit with the magnet foot's track turned by yaw_rad
  // about anchor_m, given the fit's model p = pivot + Rz (p_i - pivot) + T_c:
  // T_c = (I - Rz) (anchor - pivot), horizontal.
  static Vec3<T> heading_start_T_c(const Vec3<T>& anchor_m, const Vec3<T>& pivot_m, T yaw_rad) {
    const Vec3<T> lever(anchor_m.x() - pivot_m.x(), anchor_m.y() - pivot_m.y(), T(0));
    return lever - RelPoseFit<T>::heading_turn(yaw_rad) * lever;
  }
  // The pattern's entry e: pairs of opposite signs, ranks interleaved
  // (along, across, heading of rank 1, then of rank 2, ...), nearest first.
  SearchStart<T> start(int e) const;
  int pattern_size() const {
    return 2 * (config_.search_steps + config_.search_cross_steps + config_.search_heading_steps);
  }

 private:
  // The coarse starts from entry cursor on; best: the lowest-rms usable end,
  // kept if better (have: best holds one). Returns have.
  bool coarse_search(const SegmentBuffer<T>& seg, int cursor, const Vec3<T>& anchor_m, RelPoseFitResult<T>& best,
                     bool have) const;

  const RelPoseConfig<T>& config_;
  RelPoseFit<T> fit_;
  int cursor_ = 0;
};

extern template class SegmentSearch<float>;
extern template class SegmentSearch<double>;

}  // namespace magstride
