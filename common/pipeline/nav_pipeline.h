// The one pipeline object: samples of both feet in, positions and stance events
// out. The firmware app, the posix port and the offline evaluation all run this,
// so that no tool re-implements the navigation.
//
// Foot 0 is the left (magnet) boot, foot 1 the right (magnetometer) boot. A
// recording of one foot runs with only that foot present.
#pragma once

#include <cstdint>

#include "common/nav/foot_navigator.h"
#include "common/relpose/relpose_corrector.h"

namespace magstride {

enum Foot : int { kLeftFoot = 0, kRightFoot = 1, kFootCount = 2 };

template <typename T>
struct PipelineConfig {
  FootNavConfig<T> foot[kFootCount];
  bool foot_present[kFootCount] = {true, true};
  RelPoseConfig<T> relpose;  // the magnet correction (classical: off)
};

template <typename T>
struct PipelineInput {
  int64_t time_us = 0;
  ImuSample<T> imu[kFootCount];
  // -1: the detector decides; 0/1: externally given still flag for the sample
  // each foot's output is about (see FootNavigator::step).
  int8_t still_override[kFootCount] = {-1, -1};
  // The magnetometer (right boot), sensor axes; only when mag_valid.
  Vec3<T> mag_uT = Vec3<T>::Zero();
  bool mag_valid = false;
  // How long before time_us the magnetometer took that reading (its
  // data-ready instant, captured by a timer; 0: taken at time_us). At its own
  // ODR a reading is up to one IMU period old; the fit takes both feet's
  // poses at that instant (a swing turns the sensor through the Earth field
  // by up to 25 mrad in 2.5 ms, docs/relpose-fit.md).
  int32_t mag_age_us = 0;
  // false: no sample from this foot's IMU this cycle (link lost). The foot
  // is not stepped; when it returns it restarts across the gap at its first
  // stance (FootNavigator::note_gap), placed where it last stood relative to
  // the other foot at a stance start (else moved by the other's displacement).
  bool imu_valid[kFootCount] = {true, true};
};

template <typename T>
struct PipelineOutput {
  int64_t time_us = 0;
  FootOutput<T> foot[kFootCount];
  bool fit_ran = false;  // a T_c/C_c fit ran at this step (result in `fit`)
  RelPoseFitResult<T> fit;
};

template <typename T>
class NavPipeline {
 public:
  explicit NavPipeline(const PipelineConfig<T>& config);

  PipelineOutput<T> step(const PipelineInput<T>& input);
  // The deferred T_c/C_c fit (RelPoseConfig::apply_delay_samples > 0 and
  // fit_in_step false): call from a context step() may preempt.
  bool run_pending_fit() { return corrector_.run_pending_fit(); }
  bool fit_pending() const { return corrector_.fit_pending(); }

  const FootNavigator<T>& foot(int i) const { return feet_[i]; }
  FootNavigator<T>& mutable_foot(int i) { return feet_[i]; }
  bool present(int i) const { return config_.foot_present[i]; }
  const RelPoseCorrector<T>& corrector() const { return corrector_; }

 private:
  PipelineConfig<T> config_;
  FootNavigator<T> feet_[kFootCount];
  RelPoseCorrector<T> corrector_;
  // Magnetometer readings delayed like the feet's outputs (FootNavigator::delay).
  Vec3<T> mag_fifo_[FootNavigator<T>::kMaxDelay + 1];
  bool mag_valid_fifo_[FootNavigator<T>::kMaxDelay + 1] = {};
  int32_t mag_age_fifo_[FootNavigator<T>::kMaxDelay + 1] = {};
  int mag_head_ = 0;
  bool in_gap_[kFootCount] = {false, false};
  Vec3<T> gap_other_start_m_[kFootCount] = {Vec3<T>::Zero(), Vec3<T>::Zero()};
  // Heading of each foot at its last stance, and of the left relative to the
  // right at their last common stance: what a foot back from a gap turns to.
  T stance_yaw_[kFootCount] = {T(0), T(0)};
  T rel_yaw_left_right_ = T(0);
  bool have_rel_yaw_ = false;
  // Where each foot stood (and headed) relative to where the other last
  // stood, at its last stance starts, in that stance's heading frame: a foot
  // back from a gap restarts at its first stance, the same phase of the
  // gait, so this puts it within the stride-to-stride variation of where it is.
  // The last three records per foot (a ring, slot = record count % 3): the
  // offset, and the own heading minus the other's last planted one.
  Vec3<T> stance_offset_ring_[kFootCount][3] = {};
  T stance_dyaw_ring_[kFootCount][3] = {};
  uint32_t stance_records_[kFootCount] = {0, 0};
  // Each foot where it last stood: position, heading's cos and sin.
  Vec3<T> stance_pos_[kFootCount] = {Vec3<T>::Zero(), Vec3<T>::Zero()};
  T stance_c_[kFootCount] = {T(1), T(1)}, stance_s_[kFootCount] = {T(0), T(0)};
  bool have_stance_pos_[kFootCount] = {false, false};
};

extern template class NavPipeline<float>;
extern template class NavPipeline<double>;

}  // namespace magstride
