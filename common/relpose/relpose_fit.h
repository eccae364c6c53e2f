// The T_c / C_c fit (../shared/seed/METHOD.md, variant A, field matching),
// fixed size and fixed iteration count, no allocation.
//
// Segment: the magnetometer boot's stance, while the magnet boot swings past.
// For each magnetometer sample i of the segment the buffer holds the sensor's
// position s_i and attitude R_s,i (navigation frame, from the magnetometer
// foot's track), the magnet's position p_i and attitude R_m,i (from the magnet
// foot's track, lever arm and mounting applied) and the reading y_i (sensor
// axes, uT).
//
// Correction (decided here, the document leaves it open): C_c turns the
// magnet's attitude, and its track about the first position p_0 by C_c's
// heading psi only (RelPoseFitConfig::track_turns_about_vertical, default;
// or by all of C_c, the rigid model), then T_c translates it:
//   p_i' = p_0 + Rz(psi) (p_i - p_0) + T_c,   R_m,i' = C_c R_m,i.
// A foot's tilt error (its accelerometer bias over g) is constant and turns
// its magnet, not its track; the rigid model swings the track about p_0 by
// it and, over a stride-long lever, puts mm of error into T_c.
// Prediction: b_i = R_s,i' R_m,i' B(R_m,i'' (s_i - p_i')) with B the magnet
// model in its own frame.
//
// Ambient field and offset: while the magnetometer foot is still, the Earth
// field, indoor anomalies and the sensor's hard iron add a field in sensor
// axes that is not estimated as a parameter but eliminated (variable
// projection): the normal equations stay 6x6 and the ambient comes out as a
// by-product. Its three models (constant; turning with a rolling still
// sensor; a swinging sensor in the Earth field) are in relpose_ambient.h,
// the damped least-squares loop in damped_least_squares.h, the prediction's
// Jacobian (left increments C_c <- exp([dth x]) C_c, T_c <- T_c + dT) with
// its derivation at predict_with_track() in relpose_fit.cpp.
//
// Observability: a single dipole leaves the rotation about its own axis
// unobservable, so a weak prior on the rotation (sigma prior_rot_rad) keeps
// the normal matrix regular; the covariance reports what the data did not
// determine, and the fit is rejected when the position is not determined.
#pragma once

#include <cstdint>

#include "common/eigen.h"
#include "common/field/dipole_field.h"

namespace magstride {

template <typename T>
struct RelPoseSample {
  Vec3<T> sensor_pos_n_m = Vec3<T>::Zero();
  Mat3<T> C_nav_from_sensor = Mat3<T>::Identity();
  Vec3<T> magnet_pos_n_m = Vec3<T>::Zero();
  Mat3<T> C_nav_from_magnet = Mat3<T>::Identity();
  Vec3<T> field_uT = Vec3<T>::Zero();
};

// Which foot stands still during the segment. kSensorStill: METHOD.md step 3,
// the magnetometer boot stands while the magnet boot swings past; the ambient
// field (Earth, anomalies, hard iron) is one constant vector in sensor axes.
// kSensorMoving: step 4, the magnet boot stands while the magnetometer swings
// past it; the sensor turns through the Earth field, so the ambient in sensor
// axes is R_s,i' e + o (e the field in the navigation frame, o the hard iron),
// both eliminated as linear nuisance parameters (docs/relpose-fit.md).
enum class SegmentKind : uint8_t { kSensorStill = 0, kSensorMoving = 1 };

// Fixed-capacity segment. When a segment is longer than kCapacity magnetometer
// samples (a stop: both feet still for seconds), every second sample is
// dropped and the stride doubles, so the buffer always spans the whole
// segment at a coarser rate; no sample is ever written out of bounds.
template <typename T>
class SegmentBuffer {
 public:
  static constexpr int kCapacity = 128;  // ~0.83 s at 155 Hz before thinning (three buffers: RAM)
  explicit SegmentBuffer(SegmentKind kind = SegmentKind::kSensorStill) : kind_(kind) {}
  void clear() { count_ = 0; stride_ = 1; phase_ = 0; }
  void push(const RelPoseSample<T>& s);
  SegmentKind kind() const { return kind_; }
  int size() const { return count_; }
  int stride() const { return stride_; }
  const RelPoseSample<T>& operator[](int i) const { return samples_[i]; }

 private:
  RelPoseSample<T> samples_[kCapacity];
  int count_ = 0, stride_ = 1, phase_ = 0;
  SegmentKind kind_ = SegmentKind::kSensorStill;
};

enum class FitStatus : uint8_t {
  kOk = 0,
  kTooFewSamples = 1,    // after rejecting weak and saturated samples
  kIllConditioned = 2,   // position (or the eliminated ambient) not determined by the data
  kNotConverged = 3,     // still stepping (|dx| > 1e-3) at the last iteration
  kLargeResidual = 4,    // model does not explain the readings (anomaly, wrong pairing)
  // The model gives no residual at the start: the magnet inside the dipole
  // model's minimum range of the sensor, or (variant B) a reading equal to
  // its prediction. A singular ambient elimination is kIllConditioned.
  kPredictionFailed = 5,
};
// FitStatus values, for counters indexed by status (new values go at the end:
// the --fits CSV carries the number).
constexpr int kFitStatusCount = 6;

// METHOD.md's two costs: A matches the field vector (ambient eliminated), B
// matches |reading - magnet| to the geomagnetic magnitude (eliminated as the
// segment's constant: indoors the local magnitude is not known in advance).
enum class FitVariant : uint8_t { kFieldMatching = 0, kGeomagneticResidual = 1 };

template <typename T>
struct RelPoseFitConfig {
  FitVariant variant = FitVariant::kFieldMatching;
  int iterations = 6;            // Gauss-Newton/LM steps (docs/relpose-fit.md: why 6)
  T lambda0 = T(1e-3);           // initial LM damping (relative to the diagonal)
  T min_signal_uT = T(2.0);      // magnet field variation below this: not seen
  T saturation_uT = T(1550.0);   // |reading| per axis at or above: saturated
  T noise_uT = T(0.5);           // per axis: sensor noise
  // The point dipole against the finite magnet (<= 1.2 % of |B| at 5-10 cm,
  // docs/calibration.md) plus the tracks' own error within a segment (1 mm at
  // 10 cm is 3 % of |B|). 0.08 chosen on development seeds 101-120 once the
  // optimiser converged (lost lock: 0.02: 3, 0.05: 2, 0.08: 0 of 20 walks).
  T model_rel_error = T(0.08);
  T huber_k = T(3.0);            // robust loss threshold, in noise units
  T prior_rot_rad = T(0.05);     // weak prior on each rotation component
  T max_pos_sigma_m = T(0.05);   // reject when the position is less determined
  T max_rms_norm = T(2.0);       // reject when the weighted rms residual exceeds this many sigmas
  int min_samples = 12;
  // What the rotation turns. false: the magnet's track and its attitude
  // (the document's rigid C_c). true: the attitude by all of C_c, the track
  // only about the vertical (through p_0, by C_c's heading): a foot's tilt
  // error (its accelerometer bias over g: a few mrad, constant) turns its
  // magnet but does not swing its track about the segment's start, and
  // with the rigid model a stride-long lever turned those mrad into mm of
  // position (docs/relpose-fit.md, "What the rotation turns"). Measured,
  // straight59 20 seeds, chain mode: body 0.310 -> 0.276 m, height 0.179 ->
  // 0.150 m; fused and classical unchanged within 2 cm.
  bool track_turns_about_vertical = true;
  // Step 3's ambient as step 4's, R_s,i' e + o (e the field in the
  // navigation frame, o the hard iron, both eliminated; written as
  // c + (R_s,i - R_s,0)' e, c the ambient at the first sample, for float),
  // not one constant: the standing foot is never still, it rolls by ~0.04
  // rad through each stance (docs/simulator.md), and the 50 uT Earth field
  // turns with the sensor by ~2 uT, which the constant took for magnet
  // signal. Measured, straight59 20 seeds, paired against the constant
  // (docs/relpose-fit.md): the feet's relative end error falls in every
  // mode (fused 19 of 20 walks, mean -2.4 mm; chain -4.9 mm), the body's
  // end error does not move beyond its spread; ideal sensors, chain: 0.53
  // -> 0.08 m. Variant B keeps its scalar constant.
  bool still_sensor_turns = true;
};

template <typename T>
struct RelPoseFitResult {
  FitStatus status = FitStatus::kTooFewSamples;
  Vec3<T> T_c_m = Vec3<T>::Zero();
  Vec3<T> rot_c_rad = Vec3<T>::Zero();  // C_c = exp([rot x])
  Eigen::Matrix<T, 6, 6> covariance = Eigen::Matrix<T, 6, 6>::Zero();  // [T_c; rot]
  // Eliminated ambient, sensor axes: kSensorStill the ambient at the
  // segment's first sample used (the constant c; with still_sensor_turns
  // R_s,0' e + o); kSensorMoving the hard iron o. ambient_nav_uT: e, the
  // field in the navigation frame, where the model has it.
  Vec3<T> ambient_sensor_uT = Vec3<T>::Zero();
  Vec3<T> ambient_nav_uT = Vec3<T>::Zero();
  T rms_uT = T(0);
  int used_samples = 0;
  int iterations = 0;
  Vec3<T> pivot_n_m = Vec3<T>::Zero();  // p_0
  SegmentKind kind = SegmentKind::kSensorStill;  // the segment's (step 3 or 4)
};

template <typename T>
class RelPoseFit {
 public:
  RelPoseFit(const RelPoseFitConfig<T>& config, const DipoleField<T>& magnet)
      : config_(config), magnet_(magnet) {}

  RelPoseFitResult<T> fit(const SegmentBuffer<T>& segment) const { return fit(segment, Vec3<T>::Zero()); }
  // The same started at T_c = T_init (samples are selected at that pose):
  // the corrector's search after an IMU outage, when the magnet foot may be a
  // stride away from where its track says.
  RelPoseFitResult<T> fit(const SegmentBuffer<T>& segment, const Vec3<T>& T_init) const {
    return fit(segment, T_init, config_.iterations);
  }
  // ... in at most `iterations` steps (the search's cheap coarse starts).
  RelPoseFitResult<T> fit(const SegmentBuffer<T>& segment, const Vec3<T>& T_init, int iterations) const {
    return fit(segment, T_init, T(0), iterations);
  }
  // ... and C_c started at a turn of yaw_init_rad about the vertical (the
  // search's heading starts: the feet's relative heading off since the lock).
  RelPoseFitResult<T> fit(const SegmentBuffer<T>& segment, const Vec3<T>& T_init, T yaw_init_rad,
                          int iterations) const;

  // Prediction and its Jacobian for one sample at a given correction (public
  // for the derivative tests and the host-side Ceres cross-check).
  bool predict(const RelPoseSample<T>& s, const Vec3<T>& pivot, const Vec3<T>& T_c,
               const Mat3<T>& C_c, Vec3<T>& b_uT, Eigen::Matrix<T, 3, 6>* J) const;
  // The same with the track turned about the vertical by heading_rad only
  // (track_turns_about_vertical) and the attitude by C_c.
  bool predict(const RelPoseSample<T>& s, const Vec3<T>& pivot, const Vec3<T>& T_c, const Mat3<T>& C_c,
               T heading_rad, Vec3<T>& b_uT, Eigen::Matrix<T, 3, 6>* J) const {
    return predict_turned(s, pivot, T_c, C_c, heading_turn(heading_rad), b_uT, J);
  }
  // Rz(heading_rad), for predict_turned().
  static Mat3<T> heading_turn(T heading_rad);
  // ... with Rz given (the fit computes it once per pass, not per sample).
  bool predict_turned(const RelPoseSample<T>& s, const Vec3<T>& pivot, const Vec3<T>& T_c, const Mat3<T>& C_c,
                      const Mat3<T>& Rz, Vec3<T>& b_uT, Eigen::Matrix<T, 3, 6>* J) const;

  const RelPoseFitConfig<T>& config() const { return config_; }

 private:
  // Both: the track turned by C_track (C_c when rigid) about p_0, the
  // attitude by C_c.
  bool predict_with_track(const RelPoseSample<T>& s, const Vec3<T>& pivot, const Vec3<T>& T_c, const Mat3<T>& C_c,
                          const Mat3<T>& C_track, bool rigid, Vec3<T>& b_uT, Eigen::Matrix<T, 3, 6>* J) const;
  RelPoseFitConfig<T> config_;
  DipoleField<T> magnet_;
};

extern template class SegmentBuffer<float>;
extern template class SegmentBuffer<double>;
extern template class RelPoseFit<float>;
extern template class RelPoseFit<double>;

}  // namespace magstride
