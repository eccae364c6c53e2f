#include "common/relpose/relpose_search.h"

namespace magstride {

template <typename T>
SegmentSearch<T>::SegmentSearch(const RelPoseConfig<T>& config)
    : config_(config),
      fit_(config.fit, DipoleField<T>(Vec3<T>(T(0), T(0), config.magnet_moment_Am2), Vec3<T>::Zero())) {}

template <typename T>
SearchStart<T> SegmentSearch<T>::start(int e) const {
  SearchStart<T> s;
  s.sign = e % 2 ? T(-1) : T(1);
  int pair = e / 2;
  const int ranks[3] = {config_.search_steps, config_.search_cross_steps, config_.search_heading_steps};
  int top = 0;
  for (int k = 0; k < 3; ++k) top = ranks[k] > top ? ranks[k] : top;
  for (int m = 1; m <= top; ++m)
    for (int k = 0; k < 3; ++k) {
      if (m > ranks[k]) continue;
      if (pair-- == 0) {
        s.kind = static_cast<SearchKind>(k);
        s.rank = m;
        return s;
      }
    }
  return s;
}

template <typename T>
RelPoseFitResult<T> SegmentSearch<T>::run(const SegmentBuffer<T>& seg, bool search, int cursor,
                                          const Vec3<T>& anchor_m) const {
  const RelPoseFitResult<T> first = fit_.fit(seg);
  if (!search || first.status == FitStatus::kOk || seg.size() < 2) return first;
  // Coarse: a few cheap starts (a start that is right but far may end "not
  // converged"); fine: a full fit from the lowest-rms coarse end.
  RelPoseFitResult<T> coarse = first;
  const bool have = coarse_search(seg, cursor, anchor_m, coarse,
                                  first.status == FitStatus::kNotConverged && first.T_c_m.allFinite());
  if (!have) return first;
  const RelPoseFitResult<T> fine = fit_.fit(seg, coarse.T_c_m, coarse.rot_c_rad.z(), fit_.config().iterations);
  return fine.status == FitStatus::kOk ? fine : first;
}

template <typename T>
bool SegmentSearch<T>::coarse_search(const SegmentBuffer<T>& seg, int cursor, const Vec3<T>& anchor_m,
                                     RelPoseFitResult<T>& best, bool have) const {
  // Along the magnet foot's travel during the segment (it swings past the
  // standing magnetometer foot), across it, and turned about the anchor.
  const int n = seg.size();
  Vec3<T> dir = seg[n - 1].magnet_pos_n_m - seg[0].magnet_pos_n_m;
  dir.z() = T(0);
  const T len = dir.norm();
  const int size = pattern_size();
  if (!(len > T(0.05) && size > 0)) return have;
  dir *= T(1) / len;
  const Vec3<T> across(-dir.y(), dir.x(), T(0));
  const int starts = config_.search_starts_per_segment < size ? config_.search_starts_per_segment : size;
  for (int j = 0; j < starts; ++j) {
    const SearchStart<T> s = start((cursor + j) % size);
    Vec3<T> T0;
    T yaw0 = T(0);
    if (s.kind == SearchKind::kHeading) {
      yaw0 = s.sign * T(s.rank) * config_.search_heading_step_rad;
      T0 = heading_start_T_c(anchor_m, seg[0].magnet_pos_n_m, yaw0);
    } else {
      T0 = (s.kind == SearchKind::kAlong ? dir : across) * (s.sign * T(s.rank) * config_.search_step_m);
    }
    const RelPoseFitResult<T> r = fit_.fit(seg, T0, yaw0, config_.search_coarse_iterations);
    const bool usable = r.status == FitStatus::kOk || r.status == FitStatus::kNotConverged;
    if (usable && r.T_c_m.allFinite() && (!have || r.rms_uT < best.rms_uT)) {
      best = r;
      have = true;
    }
  }
  return have;
}

template class SegmentSearch<float>;
template class SegmentSearch<double>;

}  // namespace magstride
