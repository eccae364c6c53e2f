#include "common/relpose/relpose_stance_buffers.h"

namespace magstride {

template <typename T>
void StanceBuffers<T>::push(const RelPoseSample<T>& s, const FootOutput<T>& magnet_foot,
                            const FootOutput<T>& sensor_foot, bool swing) {
  if (sensor_foot.in_stance) still_.push(s);
  if (swing && magnet_foot.in_stance) moving_.push(s);
}

template <typename T>
SegmentBuffer<T>* StanceBuffers<T>::ended(const FootOutput<T>& magnet_foot, const FootOutput<T>& sensor_foot,
                                          bool swing) {
  SegmentBuffer<T>* ended = nullptr;
  if (sensor_foot.event == StanceEvent::kStanceEnd) {
    ended = &still_;
  } else if (magnet_foot.event == StanceEvent::kStanceEnd && swing) {
    ended = &moving_;
  }
  // Both stances end here: step 3's is fitted, step 4's dropped.
  if (magnet_foot.event == StanceEvent::kStanceEnd && ended == &still_) moving_.clear();
  return ended;
}

template class StanceBuffers<float>;
template class StanceBuffers<double>;

}  // namespace magstride
