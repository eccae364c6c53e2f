// Zero-velocity (stance) detectors over a window of W samples (and, in fast
// gait, a longer one).
//
//   SHOE (GLRT, Skog et al. 2010):
//     T = 1/W sum_k ( |a_k - g a_mean/|a_mean||^2 / sigma_a^2 + |w_k|^2 / sigma_g^2 )
//   ARED (angular rate energy): T = 1/W sum_k |w_k|^2            [rad^2/s^2]
//   AMVD (acceleration moving variance): T = 1/W sum_k |a_k - a_mean|^2 [m^2/s^4]
// The foot is still when T < threshold. The window ends at the newest sample
// (with a fast-gait window and `centred`, the longer window does and the
// short one is centred in it; trailing, both end there); optionally the
// threshold follows the gait (below). FootNavigator applies the decision to
// the windows' centre (delaying its output by (span()-1)/2 samples), or to
// the newest sample with trailing windows.
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/nav/imu_sample.h"

namespace magstride {

enum class DetectorKind : uint8_t { kShoe = 0, kAred = 1, kAmvd = 2 };

template <typename T>
struct DetectorConfig {
  DetectorKind kind = DetectorKind::kShoe;
  int window = 5;               // samples, 1..kMaxWindow
  T gravity_mps2 = T(9.80665);
  // SHOE weights as PyShoe's (0.01 m/s^2, 0.01 deg/s): the rate term
  // dominates, so heel-strike ringing in the accelerometer does not hide a
  // stance. OpenShoe's 0.1 deg/s weighs the accelerometer 100x more and lost
  // most stances of fast gait on the PyShoe recordings.
  T sigma_accel_mps2 = T(0.01);
  T sigma_gyro_radps = T(0.01 * 3.14159265358979 / 180.0);
  // Still when the statistic is below this: 1e7 here means a rate of about
  // 0.55 rad/s with a still accelerometer (docs/navigation.md for the choice).
  T threshold = T(1e7);

  // Gait-adaptive threshold. In fast walking the foot never stops: PyShoe's
  // 2017-11-27 trials bottom out at 1e7-1e7.5 for ~0.1 s per stance (a
  // rolling foot, ~0.6 rad/s) where normal walking reaches 1e5-1e6, so a
  // fixed 1e7 finds almost no 40 ms stance in them. The statistic's minimum
  // over each block of adapt_block_us (1 s holds a stance at any cadence
  // above 60 strides/min) measures how still the stances are:
  //  - a block whose minimum is below threshold / adapt_margin (normal gait,
  //    or standing) puts the threshold back at `threshold` at once;
  //  - otherwise the threshold becomes adapt_margin times the median of the
  //    minima of the last adapt_blocks such blocks, at most
  //    adapt_max_threshold.
  // Both ways take one block: a fast start is followed after a second, and a
  // stand in between neither lowers the next fast walk's threshold for long
  // nor keeps a fast walk's threshold once the gait calms. The valleys are
  // V-shaped: the margin keeps the part of each closest to still.
  bool adaptive = false;
  int64_t adapt_block_us = 1000000;
  T adapt_margin = T(10);
  T adapt_max_threshold = T(1e8);
  int adapt_blocks = 3;  // 1..kAdaptBlocks
  // Fast-gait window (samples, 0 = none). The adaptation follows the minima
  // of the statistic over this longer window, and while the threshold is
  // raised that statistic decides; at the base threshold the short window
  // decides. Both are centred on the same sample. A fast stance is a rolling
  // foot whose rate wobbles: over ~15 ms the statistic crosses the raised
  // threshold inside the stance and the minimum stance drops the pieces; over
  // ~30 ms it is one valley (docs/navigation.md, "Fast-gait window"). Calm
  // stances keep the short window's sharper edges.
  int fast_window = 0;  // 0 or window..kMaxWindow; unused unless adaptive

  // Motion-following threshold (split, with adaptive). One fixed threshold
  // cannot serve every motion: a slow leg lift, a step onto a ladder rung or
  // a crawl swings with the foot turning at 0.1-0.5 rad/s, below what calls
  // a walking foot still (PyShoe's non-level trials: best fixed threshold
  // 1e6-3e6, against 1e7 for level walking and 1e8 for fast). What moves
  // with the motion is the swing's own level: the statistic's recent
  // histogram (log10 T) has two modes, still and moving, split where
  // Otsu's between-class variance peaks. Then:
  //  - away from a fast gait's raise, the threshold is the moving mode's
  //    mean lowered by split_offset_decades, at most `threshold` (level
  //    walking keeps its tuned threshold); a moving mode that would put it
  //    under split_min_threshold is a standing foot's spread, and no split;
  //  - the gait rule's raise (above) is capped at the moving mode's mean
  //    lowered by split_raise_cap_decades: blocks of a long slow motion
  //    hold no stance, and their minima, which would raise it, are swing.
  // The histogram forgets with time constant split_memory_us and is read
  // at the end of each adapt_block_us. While either mode holds less than
  // split_min_fraction of its weight, or their means lie closer than
  // split_min_separation_decades (a foot standing, or never still), or the
  // moving mode is that still, the split says nothing and the gait rule
  // alone decides.
  bool split = false;
  int64_t split_memory_us = 5000000;
  T split_offset_decades = T(1.25);
  T split_raise_cap_decades = T(0.75);
  T split_min_threshold = T(1e5);
  T split_min_fraction = T(0.2);
  T split_min_separation_decades = T(1.5);

  // Whether the decision is about the windows' centre (FootNavigator's
  // detector_centered sets it): the short window is then centred in the
  // span; otherwise both windows end at the newest sample.
  bool centred = true;
};

template <typename T>
class ZeroVelocityDetector {
 public:
  static constexpr int kMaxWindow = 32;
  static constexpr int kAdaptBlocks = 9;
  // The split's histogram: log10 T from kSplitLowDecade (statistics below
  // and above the range pile into the end bins), kSplitBinsPerDecade.
  static constexpr int kSplitBins = 64;
  static constexpr int kSplitBinsPerDecade = 8;
  static constexpr int kSplitLowDecade = 2;

  explicit ZeroVelocityDetector(const DetectorConfig<T>& config);

  // Adds a sample; returns true when the window is full and the foot is still.
  bool push(const ImuSample<T>& sample);
  // Samples a decision looks at, max(window, fast_window): both windows are
  // centred on the same sample, (span() - 1) / 2 before the newest.
  int span() const { return span_; }
  // The statistic after the last push (infinity until the window is full).
  T statistic() const { return statistic_; }
  // The threshold the last push compared with (config().threshold unless
  // adaptive).
  T threshold() const { return threshold_; }
  const DetectorConfig<T>& config() const { return config_; }
  void reset();

 private:
  // The statistic over n samples ending `back` samples before the newest.
  T compute(int n, int back) const;
  void adapt(T statistic, int64_t time_us);
  // The gait rule, then the split over it (threshold_ either way).
  void adapt_split(T fast_stat, T still_stat, int64_t time_us);
  void split_add(T statistic);
  // At a block's end: the moving mode's level from the histogram (or
  // none), then the histogram's forgetting.
  void split_close();

  DetectorConfig<T> config_;
  Vec3<T> accel_[kMaxWindow];
  Vec3<T> gyro_[kMaxWindow];
  int head_ = 0;
  int count_ = 0;
  int span_ = 1;
  T statistic_;
  T threshold_;
  // Gait adaptation: the current block and the minima of the last fast ones.
  bool block_open_ = false;
  int64_t block_start_us_ = 0;
  T block_min_;
  T block_minima_[kAdaptBlocks];
  int blocks_ = 0, block_head_ = 0;
  // The motion-following split.
  T split_hist_[kSplitBins];
  T split_decay_ = T(1);        // per adapt_block_us
  bool split_valid_ = false;    // two modes found at the last read
  T split_threshold_;           // the split's own threshold
  T split_raise_cap_;           // the highest raise it allows
  int64_t split_read_us_ = 0;
  bool gait_raised_ = false;    // threshold_ is the gait rule's raise
};

extern template class ZeroVelocityDetector<float>;
extern template class ZeroVelocityDetector<double>;

}  // namespace magstride
