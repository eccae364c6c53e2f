// The two segments being collected: the magnetometer foot's stance (step 3,
// SegmentKind::kSensorStill) and, with swing fits, the magnet foot's
// (step 4, kSensorMoving).
#pragma once

#include "common/nav/foot_navigator.h"
#include "common/relpose/relpose_fit.h"

namespace magstride {

template <typename T>
class StanceBuffers {
 public:
  // One step: a stance start clears its segment, a reading (make_sample(),
  // called only when a segment takes it) joins the standing feet's segments.
  // Returns the segment that ends here, nullptr if none (the magnetometer
  // foot's first when both end). swing: step 4's segment is collected.
  template <typename MakeSample>
  SegmentBuffer<T>* step(const FootOutput<T>& magnet_foot, const FootOutput<T>& sensor_foot, bool mag_valid,
                         bool swing, MakeSample&& make_sample) {
    if (sensor_foot.event == StanceEvent::kStanceStart) still_.clear();
    if (magnet_foot.event == StanceEvent::kStanceStart) moving_.clear();
    if (mag_valid && (sensor_foot.in_stance || (swing && magnet_foot.in_stance))) {
      push(make_sample(), magnet_foot, sensor_foot, swing);
    }
    return ended(magnet_foot, sensor_foot, swing);
  }
  // Both segments dropped (a restart: they hold poses from before it).
  void clear() {
    still_.clear();
    moving_.clear();
  }

 private:
  void push(const RelPoseSample<T>& s, const FootOutput<T>& magnet_foot, const FootOutput<T>& sensor_foot, bool swing);
  SegmentBuffer<T>* ended(const FootOutput<T>& magnet_foot, const FootOutput<T>& sensor_foot, bool swing);

  SegmentBuffer<T> still_{SegmentKind::kSensorStill};
  SegmentBuffer<T> moving_{SegmentKind::kSensorMoving};
};

extern template class StanceBuffers<float>;
extern template class StanceBuffers<double>;

}  // namespace magstride
