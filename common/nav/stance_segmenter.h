// Turns per-sample still flags into stance phases with a minimum duration.
//
// A stance starts once the detector has said "still" for at least
// min_stance_us in a row (short still blips in mid-swing are ignored) and ends
// at the first moving sample. Start and end are emitted as events; the magnet
// fit hooks onto StanceEnd.
#pragma once

#include <cstdint>

namespace magstride {

enum class StanceEvent : uint8_t { kNone = 0, kStanceStart = 1, kStanceEnd = 2 };

struct StanceSegmenterConfig {
  int64_t min_stance_us = 40000;
};

class StanceSegmenter {
 public:
  explicit StanceSegmenter(const StanceSegmenterConfig& config) : config_(config) {}

  // One sample's still flag; returns the event at this sample, if any.
  StanceEvent update(bool still, int64_t time_us);
  bool in_stance() const { return in_stance_; }
  // Time of the first still sample of the current (or last) stance.
  int64_t stance_start_us() const { return run_start_us_; }
  void reset();

 private:
  StanceSegmenterConfig config_;
  bool in_stance_ = false;
  bool in_run_ = false;
  int64_t run_start_us_ = 0;
};

}  // namespace magstride
