// The heel-strike transient: the boot rings when the heel lands, a damped
// vertical oscillation on top of the gait's smooth acceleration. Each landing
// draws its own amplitude (+-25 % at 1 sigma around the IMU's figure).
//
// Displacement D e^{-s/tau} (1 - cos w s) / 2, s the time since the landing:
// it starts and ends at rest, so the truth pose is unchanged and only the
// accelerometer sees it; its second derivative is what is added.
#pragma once

#include <array>

#include "tools/sim/random.h"
#include "tools/sim/sensor_models.h"

namespace magstride::sim {

class HeelStrikeTransient {
 public:
  explicit HeelStrikeTransient(const ImuSpec& spec);

  // Vertical acceleration (world z, m/s^2) of foot `foot` at t_s, given the
  // heel strike of its motion in progress or just ended (FootPose's
  // heel_strike_time_s, negative: none yet). A new landing draws its
  // amplitude from `rng`, times `scale` (a run's landings are harder); call
  // once per foot and sample, in time order.
  double vertical_accel_mps2(int foot, double heel_strike_time_s, double t_s, Rng& rng, double scale = 1.0);

 private:
  double peak_accel_mps2_;
  double omega_radps_, decay_s_;
  std::array<double, 2> amplitude_mps2_{0.0, 0.0};
  std::array<double, 2> landing_time_s_{-1.0, -1.0};
};

}  // namespace magstride::sim
