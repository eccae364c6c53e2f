#include "common/pipeline/pipeline_defaults.h"

#include <cmath>

#include "common/nav/earth.h"
#include "common/pipeline/settings.h"
#include "common/protocol/sil_stream.h"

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
  apply_setting_defaults(cfg, rate_hz);
  // The default fast-gait window is held to 3 samples at least, as the
  // window is (--set fast_window_s rounds alone): the same from 100 Hz up.
  const int fast_window = detector_window_samples(find_setting("fast_window_s")->default_value, rate_hz);
  for (auto& f : cfg.foot) {
    f.strapdown.gravity_mps2 = EarthModel::normal_gravity_mps2(latitude_rad, 0.0);
    // Only the vertical Earth rate is compensated: its horizontal part needs
    // true north, which a foot-mounted INS indoors does not know.
    f.strapdown.earth_rate_n_radps = Eigen::Vector3d(0, 0, EarthModel::kEarthRate_radps * std::sin(latitude_rad));
    f.detector.gravity_mps2 = f.strapdown.gravity_mps2;
    f.detector.fast_window = fast_window;
  }
  return cfg;
}

template <typename T>
PipelineConfig<T> cast_config(const PipelineConfig<double>& cfg_d) {
  PipelineConfig<T> cfg;
  copy_settings(cfg_d, cfg);
  // What the table does not hold: which feet a recording has, what the
  // latitude and the magnet's axis give, and the detector's copies of the
  // foot's gravity and centring (FootNavigator sets the latter from its own).
  for (int f = 0; f < kFootCount; ++f) {
    cfg.foot_present[f] = cfg_d.foot_present[f];
    const auto& a = cfg_d.foot[f];
    auto& b = cfg.foot[f];
    b.strapdown.earth_rate_n_radps = a.strapdown.earth_rate_n_radps.template cast<T>();
    b.detector.gravity_mps2 = T(a.detector.gravity_mps2);
    b.detector.centred = a.detector.centred;
  }
  cfg.relpose.C_left_body_from_magnet = cfg_d.relpose.C_left_body_from_magnet.template cast<T>();
  return cfg;
}

template PipelineConfig<float> cast_config<float>(const PipelineConfig<double>&);
template PipelineConfig<double> cast_config<double>(const PipelineConfig<double>&);

namespace {
// The header's value as it is (decode_sil_header has checked it), through
// the table.
void put(PipelineConfig<double>& c, const char* name, double value, double rate_hz) {
  if (const Setting* s = find_setting(name)) set_setting(*s, c, value, rate_hz);
}
}  // namespace

PipelineConfig<float> sil_pipeline_config(const SilHeader& h) {
  const double rate_hz = double(h.rate_hz);
  PipelineConfig<double> c = default_pipeline_config(rate_hz, double(h.latitude_rad));
  c.foot_present[kLeftFoot] = (h.feet_present & 1u) != 0;
  c.foot_present[kRightFoot] = (h.feet_present & 2u) != 0;
  put(c, "correction_mode", h.mode, rate_hz);
  put(c, "fit_delay_samples", h.fit_delay_samples, rate_hz);
  put(c, "fit_in_step", 1, rate_hz);  // the app turns it off where a background context runs it
  const char* magnet_pos[3] = {"magnet_pos_x", "magnet_pos_y", "magnet_pos_z"};
  const char* magnetometer_pos[3] = {"magnetometer_pos_x", "magnetometer_pos_y", "magnetometer_pos_z"};
  const char* lever[3] = {"forefoot_lever_x", "forefoot_lever_y", "forefoot_lever_z"};
  const char* accel_clip[3] = {"accel_clip_x", "accel_clip_y", "accel_clip_z"};
  for (int i = 0; i < 3; ++i) {
    put(c, magnet_pos[i], double(h.magnet_pos_left_body_m[i]), rate_hz);
    put(c, magnetometer_pos[i], double(h.magnetometer_pos_right_body_m[i]), rate_hz);
    put(c, lever[i], double(h.forefoot_lever_b_m[i]), rate_hz);
    // As magstride-eval sets them from the sensor's .nav (the float it casts
    // to travels, and float -> double -> float is exact).
    put(c, accel_clip[i], double(h.accel_clip_mps2[i]), rate_hz);
  }
  put(c, "magnet_moment", double(h.magnet_moment_Am2), rate_hz);
  put(c, "gyro_clip", double(h.gyro_clip_radps), rate_hz);
  if (h.clip_max_run > 0) put(c, "gyro_clip_max_run_s", h.clip_max_run / rate_hz, rate_hz);
  const Eigen::Vector3d axis = Eigen::Vector3d(double(h.magnet_axis_left_body[0]), double(h.magnet_axis_left_body[1]),
                                               double(h.magnet_axis_left_body[2])).normalized();
  c.relpose.C_left_body_from_magnet = quat_from_two_unit_vectors<double>(Eigen::Vector3d::UnitZ(), axis).toRotationMatrix();
  return cast_config<float>(c);
}

}  // namespace magstride
