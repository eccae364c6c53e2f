#include "common/pipeline/pipeline_defaults.h"

#include <cmath>

#include "common/nav/earth.h"

namespace magstride {

int detector_window_samples(double seconds, double rate_hz) {
  const long w = std::lround(seconds * rate_hz);
  return static_cast<int>(w < 3 ? 3 : (w > 31 ? 31 : w));
}

int clip_run_samples(double seconds, double rate_hz) {
  const long run = std::lround(seconds * rate_hz);
  constexpr long kMax = ClipRepair<double>::kMaxRun;
  return static_cast<int>(run < 1 ? 1 : (run > kMax ? kMax : run));
}

PipelineConfig<double> default_pipeline_config(double rate_hz, double latitude_rad) {
  PipelineConfig<double> cfg;
  for (auto& f : cfg.foot) {
    f.strapdown.gravity_mps2 = EarthModel::normal_gravity_mps2(latitude_rad, 0.0);
    // Only the vertical Earth rate is compensated: its horizontal part needs
    // true north, which a foot-mounted INS indoors does not know.
    f.strapdown.earth_rate_n_radps = Eigen::Vector3d(0, 0, EarthModel::kEarthRate_radps * std::sin(latitude_rad));
    f.detector.kind = DetectorKind::kShoe;
    f.detector.gravity_mps2 = f.strapdown.gravity_mps2;
    f.detector.window = detector_window_samples(0.0125, rate_hz);
    f.detector.threshold = 1e7;
    // Gait-adaptive above that (zero_velocity_detector.h): PyShoe's fast
    // 2017-11-27 session, median ARMSE 1.14 m -> 0.17 m, worst trial
    // 5.8 m -> 0.45 m; the normal-gait recordings and the simulator do not move.
    f.detector.adaptive = true;
    // While the threshold is raised, a ~30 ms window decides (docs/navigation.md,
    // "Fast-gait window"): a rolling foot's rate wobbles within its short
    // stance, and the longer average makes its valley one valley. (The
    // detector takes a fast window shorter than its window as the window.)
    f.detector.fast_window = detector_window_samples(0.03, rate_hz);
    f.stance.min_stance_us = 40000;
    f.align_us = 1000000;
    // The clip repair stays off (every level 0) unless a sensor's range is
    // reached in walking (tools/params/nav/*.nav); when on, a clipped run may
    // last 80 ms: the PyShoe GX5-25's longest are 12 gyro samples at 200 Hz.
    f.clip.max_run = clip_run_samples(0.08, rate_hz);
  }
  return cfg;
}

template <typename T>
PipelineConfig<T> cast_config(const PipelineConfig<double>& cfg_d) {
  PipelineConfig<T> cfg;
  for (int f = 0; f < kFootCount; ++f) {
    cfg.foot_present[f] = cfg_d.foot_present[f];
    const auto& a = cfg_d.foot[f];
    auto& b = cfg.foot[f];
    b.strapdown.gravity_mps2 = T(a.strapdown.gravity_mps2);
    b.strapdown.earth_rate_n_radps = a.strapdown.earth_rate_n_radps.template cast<T>();
    b.detector.kind = a.detector.kind;
    b.detector.window = a.detector.window;
    b.detector.gravity_mps2 = T(a.detector.gravity_mps2);
    b.detector.sigma_accel_mps2 = T(a.detector.sigma_accel_mps2);
    b.detector.sigma_gyro_radps = T(a.detector.sigma_gyro_radps);
    b.detector.threshold = T(a.detector.threshold);
    b.detector.adaptive = a.detector.adaptive;
    b.detector.adapt_block_us = a.detector.adapt_block_us;
    b.detector.adapt_blocks = a.detector.adapt_blocks;
    b.detector.fast_window = a.detector.fast_window;
    b.detector.centred = a.detector.centred;
    b.detector.adapt_margin = T(a.detector.adapt_margin);
    b.detector.adapt_max_threshold = T(a.detector.adapt_max_threshold);
    b.stance = a.stance;
    b.noise = a.noise.template cast<T>();
    b.align_us = a.align_us;
    b.align_min_us = a.align_min_us;
    b.align_gyro_sd_max_radps = T(a.align_gyro_sd_max_radps);
    b.zero_rate_update = a.zero_rate_update;
    b.detector_centered = a.detector_centered;
    b.forefoot_lever_b_m = a.forefoot_lever_b_m.template cast<T>();
    b.rocker_flat_rate_radps = T(a.rocker_flat_rate_radps);
    b.clip.gyro_radps = T(a.clip.gyro_radps);
    b.clip.accel_mps2 = a.clip.accel_mps2.template cast<T>();
    b.clip.max_run = a.clip.max_run;
    cfg.screen[f] = cfg_d.screen[f].template cast<T>();
  }
  // All of it: before, 25 of its 44 settings fell back to their defaults in
  // the float configuration the firmware runs.
  cfg.relpose = cfg_d.relpose.template cast<T>();
  return cfg;
}

template PipelineConfig<float> cast_config<float>(const PipelineConfig<double>&);
template PipelineConfig<double> cast_config<double>(const PipelineConfig<double>&);

}  // namespace magstride
