#include "common/pipeline/settings.h"

#include <cmath>
#include <cstring>
#include <type_traits>

#include "common/pipeline/pipeline_defaults.h"

namespace magstride {

namespace {

template <typename M>
double raw_of(const M& m) {
  if constexpr (std::is_enum_v<M>) {
    return static_cast<double>(static_cast<int>(m));
  } else if constexpr (std::is_same_v<M, bool>) {
    return m ? 1.0 : 0.0;
  } else {
    return static_cast<double>(m);
  }
}

// raw is a whole number for every integer member (set_setting's conversion
// or a value read from one): the casts are exact.
template <typename M>
void assign_raw(M& m, double raw) {
  if constexpr (std::is_enum_v<M>) {
    m = static_cast<M>(static_cast<int>(raw));
  } else if constexpr (std::is_same_v<M, bool>) {
    m = raw != 0.0;
  } else {
    m = static_cast<M>(raw);
  }
}

// One generic accessor pair, instantiated for float and double.
template <typename Get, typename Set>
constexpr SettingAccess access_of(Get get, Set set, bool per_foot) {
  SettingAccess a;
  a.get_f = get;
  a.set_f = set;
  a.get_d = get;
  a.set_d = set;
  a.per_foot = per_foot;
  return a;
}

#define MS_FOOT(member)                                                      \
  access_of([](const auto& c, int f) { return raw_of(c.foot[f].member); },  \
            [](auto& c, int f, double v) { assign_raw(c.foot[f].member, v); }, true)
#define MS_SCREEN(member)                                                      \
  access_of([](const auto& c, int f) { return raw_of(c.screen[f].member); },  \
            [](auto& c, int f, double v) { assign_raw(c.screen[f].member, v); }, true)
#define MS_RELPOSE(member)                                                 \
  access_of([](const auto& c, int) { return raw_of(c.relpose.member); },  \
            [](auto& c, int, double v) { assign_raw(c.relpose.member, v); }, false)

// Help text stays off the MCU's flash: only the host prints it.
constexpr const char* words(const char* text) {
#ifdef MAGSTRIDE_TARGET
  (void)text;
  return "";
#else
  return text;
#endif
}

struct Range {
  double min, max;
  bool above_min;
};
constexpr Range in(double lo, double hi) { return {lo, hi, false}; }
constexpr Range above(double lo, double hi) { return {lo, hi, true}; }

constexpr Setting make(const char* name, const char* unit, SettingKind kind, double def, Range r, SettingScope where,
                       SettingAccess a, const char* help) {
  Setting s;
  s.name = name;
  s.unit = unit;
  s.kind = kind;
  s.default_value = def;
  s.min = r.min;
  s.max = r.max;
  s.above_min = r.above_min;
  s.where = where;
  s.access = a;
  s.help = words(help);
  return s;
}
constexpr Setting real(const char* name, const char* unit, double def, Range r, SettingScope where, SettingAccess a,
                       const char* help) {
  return make(name, unit, SettingKind::kReal, def, r, where, a, help);
}
constexpr Setting integer(const char* name, const char* unit, double def, Range r, SettingScope where,
                          SettingAccess a, const char* help) {
  return make(name, unit, SettingKind::kInteger, def, r, where, a, help);
}
constexpr Setting flag(const char* name, bool def, SettingScope where, SettingAccess a, const char* help) {
  return make(name, "0/1", SettingKind::kFlag, def ? 1.0 : 0.0, in(0, 1), where, a, help);
}
// A time in seconds, held as `conversion` makes it.
constexpr Setting seconds(const char* name, double def, Range r, SettingScope where, SettingConversion conversion,
                          SettingAccess a, const char* help) {
  Setting s = make(name, "s", SettingKind::kReal, def, r, where, a, help);
  s.conversion = conversion;
  return s;
}
constexpr Setting range_said(Setting s, const char* text) {
  s.range_words = text;
  return s;
}
constexpr Setting set_by(Setting s, const char* text) {
  s.set_by = words(text);
  return s;
}
constexpr Setting default_said(Setting s, const char* text) {
  s.default_words = words(text);
  return s;
}

using S = SettingScope;
using C = SettingConversion;
constexpr SettingAccess kNotInConfig{};
constexpr double kPi = 3.14159265358979;

// Defaults: the struct initialisers' values, and default_pipeline_config's
// where it sets its own (the detector's gait adaptation, the windows scaled
// to the rate, gravity at the latitude). The CastConfig test checks both.
constexpr Setting kSettings[] = {
    // The filter (FilterNoise): process noise as densities, measurement and
    // initial standard deviations.
    real("accel_noise", "m/s^2/sqrt(Hz)", 0.03, above(0, 10), S::kFilter, MS_FOOT(noise.accel_noise_mps2_rthz),
         "accelerometer white noise"),
    real("gyro_noise", "rad/s/sqrt(Hz)", 5.5e-4, above(0, 1), S::kFilter, MS_FOOT(noise.gyro_noise_radps_rthz),
         "gyro white noise"),
    real("accel_bias_rw", "m/s^3/sqrt(Hz)", 1e-5, in(0, 1), S::kFilter, MS_FOOT(noise.accel_bias_rw_mps3_rthz),
         "accelerometer bias random walk"),
    real("gyro_bias_rw", "rad/s^2/sqrt(Hz)", 1e-7, in(0, 1), S::kFilter, MS_FOOT(noise.gyro_bias_rw_radps2_rthz),
         "gyro bias random walk"),
    real("zupt_sigma", "m/s", 0.01, above(0, 10), S::kFilter, MS_FOOT(noise.zupt_sigma_mps),
         "zero-velocity update's standard deviation"),
    real("zaru_sigma", "rad/s", 0.005, above(0, 10), S::kFilter, MS_FOOT(noise.zaru_sigma_radps),
         "zero-angular-rate update's standard deviation"),
    real("init_pos_sigma", "m", 1e-3, above(0, 100), S::kFilter, MS_FOOT(noise.init_pos_sigma_m),
         "initial position standard deviation after the alignment"),
    real("init_vel_sigma", "m/s", 1e-2, above(0, 100), S::kFilter, MS_FOOT(noise.init_vel_sigma_mps),
         "initial velocity standard deviation"),
    real("init_tilt_sigma", "rad", 0.01, above(0, kPi), S::kFilter, MS_FOOT(noise.init_tilt_sigma_rad),
         "initial roll and pitch standard deviation"),
    real("init_yaw_sigma", "rad", 1e-3, above(0, kPi), S::kFilter, MS_FOOT(noise.init_yaw_sigma_rad),
         "initial heading standard deviation (the heading defines the frame)"),
    real("init_accel_bias_sigma", "m/s^2", 1e-3, above(0, 10), S::kFilter,
         MS_FOOT(noise.init_accel_bias_sigma_mps2), "accelerometer bias prior"),
    real("init_gyro_bias_sigma", "rad/s", 3e-5, above(0, 10), S::kFilter, MS_FOOT(noise.init_gyro_bias_sigma_radps),
         "gyro bias prior (after the alignment's still window)"),
    flag("zaru", false, S::kFilter, MS_FOOT(zero_rate_update), "1: zero-angular-rate updates at stance"),
    default_said(
        real("gravity", "m/s^2", 9.80665, above(0, 20), S::kFilter,
             access_of([](const auto& c, int f) { return raw_of(c.foot[f].strapdown.gravity_mps2); },
                       [](auto& c, int f, double v) {
                         assign_raw(c.foot[f].strapdown.gravity_mps2, v);
                         assign_raw(c.foot[f].detector.gravity_mps2, v);
                       },
                       true),
             "local gravity, for the strapdown and the detector (default: WGS-84 normal gravity at the latitude)"),
        "WGS-84"),

    // The zero-velocity detector (DetectorConfig).
    set_by(integer("detector_kind", "", 0, in(0, 2), S::kDetector, MS_FOOT(detector.kind),
                   "0 SHOE, 1 ARED, 2 AMVD"),
           "magstride-eval --detector"),
    seconds("window_s", 0.0125, above(0, 1), S::kDetector, C::kWindow, MS_FOOT(detector.window),
            "detector window (3..31 samples at the rate; magstride-eval --window N in samples)"),
    real("detector_threshold", "", 1e7, above(0, 1e30), S::kDetector, MS_FOOT(detector.threshold),
         "still below this statistic (SHOE's; magstride-eval's --threshold, and 0.05 for ared and amvd)"),
    real("sigma_accel", "m/s^2", 0.01, above(0, 10), S::kDetector, MS_FOOT(detector.sigma_accel_mps2),
         "SHOE's accelerometer weight"),
    real("sigma_gyro", "rad/s", 0.01 * 3.14159265358979 / 180.0, above(0, 10), S::kDetector,
         MS_FOOT(detector.sigma_gyro_radps), "SHOE's gyro weight"),
    // Gait-adaptive (zero_velocity_detector.h): PyShoe's fast 2017-11-27
    // session, median ARMSE 1.14 m -> 0.17 m, worst trial 5.8 m -> 0.45 m;
    // the normal-gait recordings and the simulator do not move.
    flag("adaptive", true, S::kDetector, MS_FOOT(detector.adaptive), "1: gait-adaptive detector threshold"),
    seconds("adapt_block_s", 1.0, above(0, 60), S::kDetector, C::kMicroseconds, MS_FOOT(detector.adapt_block_us),
            "block over which the adaptation takes the statistic's minimum"),
    real("adapt_margin", "", 10, above(0, 1e6), S::kDetector, MS_FOOT(detector.adapt_margin),
         "raised threshold over the median of the blocks' minima"),
    real("adapt_max", "", 1e8, above(0, 1e30), S::kDetector, MS_FOOT(detector.adapt_max_threshold),
         "highest raised threshold"),
    integer("adapt_blocks", "", 3, in(1, ZeroVelocityDetector<double>::kAdaptBlocks), S::kDetector,
            MS_FOOT(detector.adapt_blocks), "blocks whose minima's median raises the threshold"),
    // The motion-following split (zero_velocity_detector.h; measured on
    // PyShoe's non-level and level trials and the OpenShoe loops,
    // docs/navigation.md "Motion-following threshold").
    flag("adapt_split", true, S::kDetector, MS_FOOT(detector.split),
         "1: the adaptive threshold also follows the moving mode of the statistic's recent histogram"),
    seconds("split_memory_s", 5.0, above(0, 600), S::kDetector, C::kMicroseconds, MS_FOOT(detector.split_memory_us),
            "the split histogram's forgetting time constant"),
    real("split_offset", "decades", 1.25, in(0, 8), S::kDetector, MS_FOOT(detector.split_offset_decades),
         "the split threshold's distance below the moving mode's mean, in decades of the statistic"),
    real("split_raise_cap", "decades", 0.75, in(-8, 8), S::kDetector, MS_FOOT(detector.split_raise_cap_decades),
         "the gait rule's raise stays at least this far below the moving mode's mean"),
    real("split_min", "", 1e5, above(0, 1e30), S::kDetector, MS_FOOT(detector.split_min_threshold),
         "lowest split threshold: a moving mode that would set one lower is a standing foot's, and no split"),
    real("split_min_fraction", "", 0.2, in(0, 0.5), S::kDetector, MS_FOOT(detector.split_min_fraction),
         "the least share of the histogram's weight in either mode for a split"),
    real("split_min_separation", "decades", 1.5, in(0, 8), S::kDetector,
         MS_FOOT(detector.split_min_separation_decades),
         "the least distance between the two modes' means for a split"),
    // While the threshold is raised, a ~30 ms window decides
    // (docs/navigation.md, "Fast-gait window"): a rolling foot's rate wobbles
    // within its short stance, and the longer average makes its valley one
    // valley. (The detector takes a fast window shorter than its window as
    // the window.)
    seconds("fast_window_s", 0.03, in(0, 1), S::kDetector, C::kFastWindow, MS_FOOT(detector.fast_window),
            "the adaptive detector's fast-gait window (0: none)"),
    flag("centered", true, S::kDetector, MS_FOOT(detector_centered), "0: trailing detector window, 1: centred"),

    // The stance segmenter and the alignment.
    seconds("min_stance_s", 0.04, in(0, 10), S::kStance, C::kMicroseconds, MS_FOOT(stance.min_stance_us),
            "shortest still run that is a stance"),
    seconds("align_s", 1.0, above(0, 600), S::kAlignment, C::kMicroseconds, MS_FOOT(align_us),
            "still time the alignment averages"),
    seconds("align_min_s", 0.2, in(0, 600), S::kAlignment, C::kMicroseconds, MS_FOOT(align_min_us),
            "shortest still time an alignment accepts"),
    real("align_gyro_sd_max", "rad/s", 0.012, in(0, 100), S::kAlignment, MS_FOOT(align_gyro_sd_max_radps),
         "the start window's rate spread up to which its mean is the gyro bias"),

    // The rocker ZUPT.
    real("forefoot_lever_x", "m", 0, in(-0.5, 0.5), S::kRocker, MS_FOOT(forefoot_lever_b_m(0)),
         "lever from the IMU to the forefoot, body x (sidecar's boot.forefoot_in_imu_body_m, then the .nav)"),
    real("forefoot_lever_y", "m", 0, in(-0.5, 0.5), S::kRocker, MS_FOOT(forefoot_lever_b_m(1)),
         "the same, body y"),
    real("forefoot_lever_z", "m", 0, in(-0.5, 0.5), S::kRocker, MS_FOOT(forefoot_lever_b_m(2)),
         "the same, body z (zero lever: the plain ZUPT)"),
    real("rocker_flat_rate", "rad/s", 0.1, in(0, 100), S::kRocker, MS_FOOT(rocker_flat_rate_radps),
         "the stance's foot-flat rate from which the lever applies"),
    real("floor_step", "m", 0.08, in(0, 1), S::kFilter, MS_FOOT(floor_step_m),
         "a stance this close in height to the foot's last floor is on it: its height is measured as the floor's "
         "(0: off)"),
    real("floor_sigma", "m", 0.01, above(0, 10), S::kFilter, MS_FOOT(floor_sigma_m),
         "the floor-level prior's standard deviation"),
    flag("rocker", true, S::kEvaluation, kNotInConfig, "0: the plain ZUPT whatever the lever"),

    // The restart after a gap (FootNavConfig::restart_*).
    real("restart_pos_sigma", "m", 0.4, in(0, 100), S::kFilter, MS_FOOT(restart_pos_sigma_m),
         "position standard deviation added when a foot restarts after a gap"),
    real("restart_vel_sigma", "m/s", 1.5, in(0, 100), S::kFilter, MS_FOOT(restart_vel_sigma_mps),
         "velocity standard deviation added at that restart"),
    real("restart_yaw_sigma", "rad", 0.05, in(0, 3.2), S::kFilter, MS_FOOT(restart_yaw_sigma_rad),
         "heading standard deviation added at that restart"),
    real("restart_tilt_sigma", "rad", 0.05, in(0, 3.2), S::kFilter, MS_FOOT(restart_tilt_sigma_rad),
         "roll and pitch standard deviation added at that restart (one standing sample levels the foot)"),

    // The clip repair (ClipRepairConfig): off (every level 0) unless a
    // sensor's range is reached in walking (tools/params/nav/*.nav).
    range_said(real("gyro_clip", "rad/s", 0, in(0, 1e6), S::kClipRepair, MS_FOOT(clip.gyro_radps),
                    "|rate| from which a gyro reading counts as clipped and its run is repaired (0: off)"),
               "0 (off) or a positive rate"),
    range_said(real("accel_clip_x", "m/s^2", 0, in(0, 1e6), S::kClipRepair, MS_FOOT(clip.accel_mps2(0)),
                    "the same for the accelerometer's x axis (0: off)"),
               "0 (off) or a positive specific force"),
    range_said(real("accel_clip_y", "m/s^2", 0, in(0, 1e6), S::kClipRepair, MS_FOOT(clip.accel_mps2(1)),
                    "the same, y axis"),
               "0 (off) or a positive specific force"),
    range_said(real("accel_clip_z", "m/s^2", 0, in(0, 1e6), S::kClipRepair, MS_FOOT(clip.accel_mps2(2)),
                    "the same, z axis"),
               "0 (off) or a positive specific force"),
    // A clipped run may last 80 ms: the PyShoe GX5-25's longest are 12 gyro
    // samples at 200 Hz.
    range_said(seconds("gyro_clip_max_run_s", 0.08, above(0, 10), S::kClipRepair, C::kClipRun,
                       MS_FOOT(clip.max_run), "the longest run repaired, gyro or accelerometer"),
               "positive"),

    // The sample screen: a sample beyond a full scale is dropped.
    range_said(real("accel_full_scale", "m/s^2", 420, above(0, 1e30), S::kScreen,
                    MS_SCREEN(accel_full_scale_mps2), "accelerometer full scale, any axis"),
               "positive"),
    range_said(real("gyro_full_scale", "rad/s", 70, above(0, 1e30), S::kScreen, MS_SCREEN(gyro_full_scale_radps),
                    "gyro full scale, any axis"),
               "positive"),
    range_said(real("mag_full_scale", "uT", 5000, above(0, 1e30), S::kScreen, MS_SCREEN(mag_full_scale_uT),
                    "magnetometer full scale, any axis"),
               "positive"),
    range_said(seconds("max_step_s", 0.05, above(0, 1e6), S::kScreen, C::kMicroseconds, MS_SCREEN(max_step_us),
                       "the longest time step integrated across"),
               "positive"),

    // The magnet correction (RelPoseConfig).
    set_by(integer("correction_mode", "", 0, in(0, 3), S::kCorrection, MS_RELPOSE(mode),
                   "0 classical, 1 patent, 2 fused, 3 chain"),
           "magstride-eval --mode"),
    real("initial_offset_x", "m", 0, in(-10, 10), S::kCorrection, MS_RELPOSE(initial_offset_m(0)),
         "donning guess: the left IMU from the right, right heading frame, x"),
    real("initial_offset_y", "m", 0.2, in(-10, 10), S::kCorrection, MS_RELPOSE(initial_offset_m(1)),
         "the same, y"),
    real("initial_offset_z", "m", 0, in(-10, 10), S::kCorrection, MS_RELPOSE(initial_offset_m(2)),
         "the same, z"),
    real("initial_pos_sigma", "m", 0.10, above(0, 100), S::kCorrection, MS_RELPOSE(initial_pos_sigma_m),
         "the donning guess's position standard deviation"),
    real("initial_yaw_sigma", "rad", 0.06, above(0, kPi), S::kCorrection, MS_RELPOSE(initial_yaw_sigma_rad),
         "the donning guess's heading standard deviation"),
    real("initial_relative_yaw", "rad", 0, in(-kPi, kPi), S::kCorrection, MS_RELPOSE(initial_relative_yaw_rad),
         "the left foot's heading minus the right's at donning"),
    real("gate_chi2", "", 22.46, above(0, 1e6), S::kCorrection, MS_RELPOSE(gate_chi2),
         "a fit's chi-square gate, 6 dof (22.46: p = 0.999)"),
    real("max_correction", "m", 0.10, above(0, 100), S::kCorrection, MS_RELPOSE(max_correction_m),
         "largest position correction believed"),
    real("max_correction_angle", "rad", 0.15, above(0, kPi), S::kCorrection, MS_RELPOSE(max_correction_rad),
         "largest rotation correction believed"),
    real("reacquire_correction", "m", 0.6, above(0, 100), S::kCorrection, MS_RELPOSE(reacquire_correction_m),
         "largest correction after an IMU outage or the frames' merge"),
    real("max_feet_apart", "m", 2.0, above(0, 1000), S::kCorrection, MS_RELPOSE(max_feet_apart_m),
         "further apart at a stance start, the magnet foot is put back beside the other"),
    flag("step4", false, S::kCorrection, MS_RELPOSE(sensor_swing_fits),
         "1: also fit while the magnet foot stands (METHOD.md step 4)"),
    flag("both_feet", true, S::kCorrection, MS_RELPOSE(fused_both_feet),
         "fused: 1 both feet share a correction, 0 the corrected foot alone"),
    flag("patent_step4_yaw", false, S::kCorrection, MS_RELPOSE(patent_step4_yaw),
         "1: patent's step 4 also turns the foot"),
    flag("share_heading", false, S::kCorrection, MS_RELPOSE(patent_share_heading),
         "1: patent's fits turn both feet, each by its share of the heading error"),
    integer("fit_delay_samples", "samples", 0, in(0, 65535), S::kCorrection, MS_RELPOSE(apply_delay_samples),
            "the firmware's deferred fit: the correction lands this many samples after the stance end"),
    flag("fit_clone", true, S::kCorrection, MS_RELPOSE(fit_clone),
         "fused: 1 a step-3 fit lands on a clone of the magnet foot's pose at its strongest reading"),
    integer("search_delay_factor", "", 3, in(0, 1000), S::kCorrection, MS_RELPOSE(search_delay_factor),
            "a searched segment's correction lands this many times later"),
    set_by(flag("fit_in_step", true, S::kCorrection, MS_RELPOSE(fit_in_step),
                "1: a deferred fit runs inside the step, 0: a background context runs it"),
           "the firmware port (its background context)"),

    // The search after a lost lock.
    real("search_step", "m", 0.2, above(0, 10), S::kSearch, MS_RELPOSE(search_step_m),
         "spacing of the search's starts along and across the travel"),
    integer("search_steps", "", 4, in(0, 100), S::kSearch, MS_RELPOSE(search_steps),
            "starts each way along the magnet foot's travel"),
    integer("search_cross_steps", "", 2, in(0, 100), S::kSearch, MS_RELPOSE(search_cross_steps),
            "starts each way across it"),
    real("search_heading_step", "rad", 0.04, in(0, kPi), S::kSearch, MS_RELPOSE(search_heading_step_rad),
         "spacing of the heading starts"),
    integer("search_heading_steps", "", 3, in(0, 100), S::kSearch, MS_RELPOSE(search_heading_steps),
            "heading starts each way"),
    real("search_heading_max_reach", "m", 2.0, in(0, 1000), S::kSearch, MS_RELPOSE(search_heading_max_reach_m),
         "the most a heading start may move the foot"),
    integer("search_starts", "", 2, in(0, 1000), S::kSearch, MS_RELPOSE(search_starts_per_segment),
            "starts tried per searched segment"),
    integer("search_coarse_iterations", "", 3, in(1, 100), S::kSearch, MS_RELPOSE(search_coarse_iterations),
            "fit iterations of each start"),
    integer("search_after_failures", "", 3, in(1, 100000), S::kSearch, MS_RELPOSE(search_after_failures),
            "fits in a row not landed after which the search runs"),

    // The T_c/C_c fit (RelPoseFitConfig).
    integer("fit_variant", "", 0, in(0, 1), S::kFit, MS_RELPOSE(fit.variant),
            "0: A field matching, 1: B geomagnetic residual"),
    integer("fit_iterations", "", 6, in(1, 100), S::kFit, MS_RELPOSE(fit.iterations),
            "Gauss-Newton/LM steps"),
    real("fit_lambda0", "", 1e-3, in(0, 1e6), S::kFit, MS_RELPOSE(fit.lambda0),
         "initial LM damping, relative to the diagonal"),
    real("min_signal", "uT", 2.0, in(0, 1e6), S::kFit, MS_RELPOSE(fit.min_signal_uT),
         "magnet field variation below this: the magnet not seen"),
    real("saturation", "uT", 1550.0, above(0, 1e6), S::kFit, MS_RELPOSE(fit.saturation_uT),
         "|reading| per axis at or above which a sample is saturated"),
    real("mag_noise", "uT", 0.5, above(0, 1e6), S::kFit, MS_RELPOSE(fit.noise_uT),
         "magnetometer noise per axis"),
    real("model_rel_error", "", 0.08, in(0, 100), S::kFit, MS_RELPOSE(fit.model_rel_error),
         "the dipole model's and the tracks' error, relative to |B|"),
    real("huber_k", "", 3.0, above(0, 1e6), S::kFit, MS_RELPOSE(fit.huber_k),
         "robust loss threshold, in noise units"),
    real("prior_rot", "rad", 0.05, above(0, 100), S::kFit, MS_RELPOSE(fit.prior_rot_rad),
         "weak prior on each rotation component"),
    real("max_pos_sigma", "m", 0.05, above(0, 100), S::kFit, MS_RELPOSE(fit.max_pos_sigma_m),
         "a fit whose position is less determined is rejected"),
    real("max_rms_norm", "", 2.0, above(0, 1e6), S::kFit, MS_RELPOSE(fit.max_rms_norm),
         "a fit whose weighted rms residual exceeds this many sigmas is rejected"),
    integer("min_fit_samples", "", 12, in(1, 100000), S::kFit, MS_RELPOSE(fit.min_samples),
            "fewest samples a fit uses"),
    flag("track_yaw", true, S::kFit, MS_RELPOSE(fit.track_turns_about_vertical),
         "1: the rotation turns the track about the vertical only, 0: the rigid track model"),
    flag("still_ambient_turns", true, S::kFit, MS_RELPOSE(fit.still_sensor_turns),
         "1: step 3's ambient turns with the sensor, 0: one constant"),

    // The boots' geometry: per boot, from the recording's sidecar or the SIL header.
    set_by(real("magnet_pos_x", "m", 0, in(-1, 1), S::kGeometry, MS_RELPOSE(magnet_pos_left_body_m(0)),
                "the magnet in the left IMU's body axes, x"),
           "the sidecar's magnet.position_in_imu_body_m"),
    set_by(real("magnet_pos_y", "m", 0, in(-1, 1), S::kGeometry, MS_RELPOSE(magnet_pos_left_body_m(1)),
                "the same, y"),
           "the sidecar's magnet.position_in_imu_body_m"),
    set_by(real("magnet_pos_z", "m", 0, in(-1, 1), S::kGeometry, MS_RELPOSE(magnet_pos_left_body_m(2)),
                "the same, z"),
           "the sidecar's magnet.position_in_imu_body_m"),
    set_by(real("magnetometer_pos_x", "m", 0, in(-1, 1), S::kGeometry,
                MS_RELPOSE(magnetometer_pos_right_body_m(0)), "the magnetometer in the right IMU's body axes, x"),
           "the sidecar's magnetometer.position_in_imu_body_m"),
    set_by(real("magnetometer_pos_y", "m", 0, in(-1, 1), S::kGeometry,
                MS_RELPOSE(magnetometer_pos_right_body_m(1)), "the same, y"),
           "the sidecar's magnetometer.position_in_imu_body_m"),
    set_by(real("magnetometer_pos_z", "m", 0, in(-1, 1), S::kGeometry,
                MS_RELPOSE(magnetometer_pos_right_body_m(2)), "the same, z"),
           "the sidecar's magnetometer.position_in_imu_body_m"),
    set_by(real("magnet_moment", "A*m^2", 0, in(0, 1e6), S::kGeometry, MS_RELPOSE(magnet_moment_Am2),
                "the magnet's dipole moment (its axis: the sidecar's magnet.axis_in_imu_body)"),
           "the sidecar's magnet.moment_Am2"),

    flag("donning_from_truth", false, S::kEvaluation, kNotInConfig,
         "1: the feet's relative start pose from the truth, as classical is scored, not the donning guess"),
};

#undef MS_FOOT
#undef MS_SCREEN
#undef MS_RELPOSE

constexpr int kSettingCount = static_cast<int>(sizeof kSettings / sizeof kSettings[0]);

template <typename T>
SettingRawGet<T> raw_get(const SettingAccess& a);
template <>
SettingRawGet<float> raw_get<float>(const SettingAccess& a) { return a.get_f; }
template <>
SettingRawGet<double> raw_get<double>(const SettingAccess& a) { return a.get_d; }
template <typename T>
SettingRawSet<T> raw_set(const SettingAccess& a);
template <>
SettingRawSet<float> raw_set<float>(const SettingAccess& a) { return a.set_f; }
template <>
SettingRawSet<double> raw_set<double>(const SettingAccess& a) { return a.set_d; }

double to_raw(SettingConversion conversion, double value, double rate_hz) {
  switch (conversion) {
    case SettingConversion::kNone: break;
    case SettingConversion::kMicroseconds: return static_cast<double>(std::llround(value * 1e6));
    case SettingConversion::kWindow: return detector_window_samples(value, rate_hz);
    case SettingConversion::kFastWindow: {
      const long w = std::lround(value * rate_hz);
      return value <= 0.0 ? 0.0 : static_cast<double>(w > 31 ? 31 : w);
    }
    case SettingConversion::kClipRun: return clip_run_samples(value, rate_hz);
  }
  return value;
}

double from_raw(SettingConversion conversion, double raw, double rate_hz) {
  switch (conversion) {
    case SettingConversion::kNone: break;
    case SettingConversion::kMicroseconds: return raw / 1e6;
    case SettingConversion::kWindow:
    case SettingConversion::kFastWindow:
    case SettingConversion::kClipRun: return raw / rate_hz;
  }
  return raw;
}

}  // namespace

const char* setting_scope_name(SettingScope scope) {
  switch (scope) {
    case SettingScope::kFilter: return "filter";
    case SettingScope::kDetector: return "detector";
    case SettingScope::kStance: return "stance";
    case SettingScope::kAlignment: return "alignment";
    case SettingScope::kRocker: return "rocker";
    case SettingScope::kClipRepair: return "clip repair";
    case SettingScope::kScreen: return "screen";
    case SettingScope::kCorrection: return "correction";
    case SettingScope::kSearch: return "search";
    case SettingScope::kFit: return "fit";
    case SettingScope::kGeometry: return "geometry";
    case SettingScope::kEvaluation: return "evaluation";
  }
  return "?";
}

int setting_count() { return kSettingCount; }

const Setting& setting_at(int index) { return kSettings[index]; }

const Setting* find_setting(const char* name) {
  for (const Setting& s : kSettings)
    if (std::strcmp(s.name, name) == 0) return &s;
  return nullptr;
}

bool setting_value_ok(const Setting& s, double value) {
  if (!std::isfinite(value)) return false;
  if (s.kind != SettingKind::kReal && value != std::floor(value)) return false;
  const bool above_min = s.above_min ? value > s.min : value >= s.min;
  return above_min && value <= s.max;
}

template <typename T>
void set_setting(const Setting& s, PipelineConfig<T>& cfg, double value, double rate_hz) {
  if (!s.in_config()) return;
  const double raw = to_raw(s.conversion, value, rate_hz);
  const SettingRawSet<T> set = raw_set<T>(s.access);
  const int feet = s.access.per_foot ? kFootCount : 1;
  for (int f = 0; f < feet; ++f) set(cfg, f, raw);
}

template <typename T>
double get_setting(const Setting& s, const PipelineConfig<T>& cfg, double rate_hz, int foot) {
  if (!s.in_config()) return NAN;
  return from_raw(s.conversion, raw_get<T>(s.access)(cfg, s.access.per_foot ? foot : 0), rate_hz);
}

template <typename T>
bool set_setting(const char* name, PipelineConfig<T>& cfg, double value, double rate_hz) {
  const Setting* s = find_setting(name);
  if (s == nullptr || !s->in_config() || !setting_value_ok(*s, value)) return false;
  set_setting(*s, cfg, value, rate_hz);
  return true;
}

void apply_setting_defaults(PipelineConfig<double>& cfg, double rate_hz) {
  for (const Setting& s : kSettings) set_setting(s, cfg, s.default_value, rate_hz);
}

template <typename T>
void copy_settings(const PipelineConfig<double>& from, PipelineConfig<T>& to) {
  for (const Setting& s : kSettings) {
    if (!s.in_config()) continue;
    const int feet = s.access.per_foot ? kFootCount : 1;
    for (int f = 0; f < feet; ++f) raw_set<T>(s.access)(to, f, s.access.get_d(from, f));
  }
}

template void set_setting<float>(const Setting&, PipelineConfig<float>&, double, double);
template void set_setting<double>(const Setting&, PipelineConfig<double>&, double, double);
template double get_setting<float>(const Setting&, const PipelineConfig<float>&, double, int);
template double get_setting<double>(const Setting&, const PipelineConfig<double>&, double, int);
template bool set_setting<float>(const char*, PipelineConfig<float>&, double, double);
template bool set_setting<double>(const char*, PipelineConfig<double>&, double, double);
template void copy_settings<float>(const PipelineConfig<double>&, PipelineConfig<float>&);
template void copy_settings<double>(const PipelineConfig<double>&, PipelineConfig<double>&);

}  // namespace magstride
