#include "tools/sim/heel_strike.h"

#include <algorithm>
#include <cmath>

namespace magstride::sim {

HeelStrikeTransient::HeelStrikeTransient(const ImuSpec& spec)
    : peak_accel_mps2_(spec.heel_strike_accel_mps2),
      omega_radps_(2.0 * M_PI * spec.heel_strike_freq_hz),
      decay_s_(spec.heel_strike_decay_s) {}

double HeelStrikeTransient::vertical_accel_mps2(int foot, double heel_strike_time_s, double t_s, Rng& rng,
                                                double scale) {
  if (heel_strike_time_s < 0.0) return 0.0;
  if (heel_strike_time_s != landing_time_s_[foot]) {
    landing_time_s_[foot] = heel_strike_time_s;
    amplitude_mps2_[foot] = peak_accel_mps2_ * std::clamp(1.0 + rng.normal(0.25), 0.3, 2.0);
    if (scale != 1.0) amplitude_mps2_[foot] *= scale;
  }
  const double s = t_s - landing_time_s_[foot];
  // After 8 decay times the ringing is below 0.04 % of its peak.
  if (s < 0.0 || s >= 8.0 * decay_s_) return 0.0;
  const double w = omega_radps_, tau = decay_s_;
  const double D = 2.0 * amplitude_mps2_[foot] / (w * w), u = std::exp(-s / tau);
  const double gs = 0.5 * (1.0 - std::cos(w * s));
  return D * u * (gs / (tau * tau) - (w / tau) * std::sin(w * s) + 0.5 * w * w * std::cos(w * s));
}

}  // namespace magstride::sim
