#include "common/nav/stance_segmenter.h"

namespace magstride {

void StanceSegmenter::reset() {
  in_stance_ = false;
  in_run_ = false;
  run_start_us_ = 0;
}

StanceEvent StanceSegmenter::update(bool still, int64_t time_us) {
  if (!still) {
    in_run_ = false;
    if (in_stance_) {
      in_stance_ = false;
      return StanceEvent::kStanceEnd;
    }
    return StanceEvent::kNone;
  }
  if (!in_run_) {
    in_run_ = true;
    run_start_us_ = time_us;
  }
  if (!in_stance_ && time_us - run_start_us_ >= config_.min_stance_us) {
    in_stance_ = true;
    return StanceEvent::kStanceStart;
  }
  return StanceEvent::kNone;
}

}  // namespace magstride
