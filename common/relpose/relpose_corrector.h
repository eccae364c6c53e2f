// How the magnet fit enters the navigation of the two feet.
//
// Shared frame: the magnet fit relates the two feet, so both must navigate in
// one frame. When both feet are first aligned and still, the left (magnet)
// foot's state is moved into the right foot's navigation frame assuming the
// donning pose: feet side by side and parallel, initial_offset_m apart (in the
// right sensor's heading frame). The fits correct what that assumption got
// wrong (the sensors' mounting yaw, the real spacing).
//
// Segments: while the right (magnetometer) foot stands, every magnetometer
// sample is buffered with both feet's poses; at its stance end the fit runs
// (METHOD.md step 3: at the end of the non-magnet foot's zero-velocity phase
// the magnet foot is corrected). The opposite case (step 4, the magnetometer
// moving past a still magnet) needs the ambient field in the navigation frame
// and is not implemented yet.
//
// Modes:
//   patent  the magnet foot is moved by T_c and rotated by C_c (about the
//           segment's first magnet position), as the document writes it;
//   fused   T_c/C_c with the fit's covariance is a measurement of the magnet
//           foot's position and attitude error in its filter, gated by a
//           chi-square test on the innovation. The other foot's errors are
//           treated as known (no joint filter yet): say so in results.
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/nav/foot_navigator.h"
#include "common/relpose/relpose_fit.h"

namespace magstride {

enum class CorrectionMode : uint8_t { kClassical = 0, kPatent = 1, kFused = 2 };

template <typename T>
struct RelPoseConfig {
  CorrectionMode mode = CorrectionMode::kClassical;
  Vec3<T> magnet_pos_left_body_m = Vec3<T>::Zero();
  Mat3<T> C_left_body_from_magnet = Mat3<T>::Identity();  // magnet frame z = moment axis
  Vec3<T> magnetometer_pos_right_body_m = Vec3<T>::Zero();  // sensor axes = right IMU axes
  T magnet_moment_Am2 = T(0);
  Vec3<T> initial_offset_m = Vec3<T>(T(0), T(0.2), T(0));  // left IMU in the right heading frame
  T initial_pos_sigma_m = T(0.03);
  T initial_yaw_sigma_rad = T(0.06);
  T gate_chi2 = T(22.46);  // 6 dof, p = 0.999
  // Corrections larger than the feet can drift apart in one step are not
  // believed, whatever the fit's covariance says (both modes).
  T max_correction_m = T(0.10);
  T max_correction_rad = T(0.15);
  RelPoseFitConfig<T> fit;
};

struct RelPoseCounters {
  uint32_t fits = 0, applied = 0, rejected_fit = 0, rejected_gate = 0, rejected_size = 0;
  uint32_t by_status[5] = {0, 0, 0, 0, 0};  // indexed by FitStatus
};

template <typename T>
class RelPoseCorrector {
 public:
  explicit RelPoseCorrector(const RelPoseConfig<T>& config);

  // Called once per pipeline step with both feet's outputs for the same
  // sample and that sample's magnetometer reading (valid false if none).
  // May change the left foot's state. Returns the fit result when a fit ran.
  bool step(FootNavigator<T>& left, FootNavigator<T>& right, const FootOutput<T>& out_left,
            const FootOutput<T>& out_right, const Vec3<T>& mag_uT, bool mag_valid,
            RelPoseFitResult<T>* result);

  bool merged() const { return merged_; }
  const RelPoseCounters& counters() const { return counters_; }

 private:
  void merge_frames(FootNavigator<T>& left, const FootNavigator<T>& right);
  void apply(FootNavigator<T>& left, const RelPoseFitResult<T>& r);

  RelPoseConfig<T> config_;
  RelPoseFit<T> fit_;
  SegmentBuffer<T> segment_;
  bool merged_ = false;
  RelPoseCounters counters_;
};

extern template class RelPoseCorrector<float>;
extern template class RelPoseCorrector<double>;

}  // namespace magstride
