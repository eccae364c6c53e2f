// Both feet's poses at a magnetometer reading's instant. A reading is taken
// up to a step before the outputs it arrives with (PipelineInput::mag_age_us):
// each foot's pose is interpolated back to it between the previous step's
// state and this step's.
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/nav/foot_navigator.h"
#include "common/relpose/relpose_config.h"
#include "common/relpose/relpose_fit.h"

namespace magstride {

template <typename T>
class ReadingInstant {
 public:
  explicit ReadingInstant(const RelPoseConfig<T>& config) : config_(config) {}

  // How far back from this step's state towards the previous step's the
  // reading lies (0..1; 0 without a previous step).
  T back_fraction(int64_t time_us, int32_t mag_age_us) const;
  // The fit's sample of a reading: both feet's poses back_fraction back,
  // with the sensor's and the magnet's mounting applied.
  RelPoseSample<T> sample(const NavState<T>& left, const NavState<T>& right, T back_fraction,
                          const Vec3<T>& mag_uT) const;
  // The states this step ended with: the next step's other end.
  void record(int64_t time_us, const NavState<T>& left, const NavState<T>& right);
  // A correction moved foot (0 left, 1 right) from before to after between
  // steps: its previous pose moves with it.
  void follow(int foot, const NavState<T>& before, const NavState<T>& after);
  // No previous step to interpolate from (a restart, an invalid output).
  void forget() { have_prev_ = false; }

 private:
  void pose_back(int foot, const NavState<T>& now, T back_fraction, Vec3<T>& pos, Mat3<T>& C) const;

  const RelPoseConfig<T>& config_;
  bool have_prev_ = false;
  int64_t prev_time_us_ = 0;
  Vec3<T> prev_pos_m_[2] = {Vec3<T>::Zero(), Vec3<T>::Zero()};
  Quat<T> prev_q_[2] = {Quat<T>::Identity(), Quat<T>::Identity()};
};

extern template class ReadingInstant<float>;
extern template class ReadingInstant<double>;

}  // namespace magstride
