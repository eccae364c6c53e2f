#include "common/nav/foot_navigator.h"

#include <cmath>

namespace magstride {

namespace {
template <typename T>
DetectorConfig<T> centred_detector_config(const FootNavConfig<T>& config) {
  DetectorConfig<T> d = config.detector;
  d.centred = config.detector_centered;
  return d;
}
}  // namespace

template <typename T>
FootNavigator<T>::FootNavigator(const FootNavConfig<T>& config)
    : config_(config),
      strapdown_(config.strapdown),
      clip_repair_(config.clip),
      detector_(centred_detector_config(config)),
      segmenter_(config.stance),
      filter_(config.noise),
      detector_delay_(config.detector_centered ? (detector_.span() - 1) / 2 : 0),
      delay_(clip_repair_.delay() + detector_delay_) {}

template <typename T>
Quat<T> FootNavigator<T>::level_attitude(const Vec3<T>& f_b) {
  // The shortest rotation that turns the specific force onto +z (ENU up),
  // then the heading removed: the sensor's x axis (or y, if x is near
  // vertical) defines the frame's +x. Square roots only (eigen.h: the same
  // bits on every target); valid for any mounting, upside-down included.
  const Quat<T> q = quat_from_two_unit_vectors<T>(f_b.normalized(), Vec3<T>::UnitZ());
  Vec3<T> axis_n = q * Vec3<T>(T(1), T(0), T(0));
  T hn = std::sqrt(axis_n.x() * axis_n.x() + axis_n.y() * axis_n.y());
  Quat<T> unyaw;
  if (hn > T(0.2)) {
    unyaw = yaw_quat_between<T>(axis_n.x() / hn, axis_n.y() / hn, T(1), T(0));
  } else {
    axis_n = q * Vec3<T>(T(0), T(1), T(0));
    hn = std::sqrt(axis_n.x() * axis_n.x() + axis_n.y() * axis_n.y());
    unyaw = yaw_quat_between<T>(axis_n.x() / hn, axis_n.y() / hn, T(0), T(1));
  }
  return (unyaw * q).normalized();
}

template <typename T>
void FootNavigator<T>::align(const ImuSample<T>& sample) {
  const T inv = T(1) / T(align_count_);
  const Vec3<T> f_mean = align_accel_sum_ * inv;
  const Vec3<T> w_mean = align_gyro_sum_ * inv;

  state_ = NavState<T>();
  state_.q_nav_from_body = level_attitude(f_mean);
  state_.gyro_bias_b_radps = Vec3<T>::Zero();
  // Spread (variance) per axis: E[(w - ref)^2] - (mean - ref)^2.
  const Vec3<T> d_mean = w_mean - align_gyro_ref_;
  const Vec3<T> var = align_gyro_dev2_sum_ * inv - d_mean.cwiseProduct(d_mean);
  const T sd_max = config_.align_gyro_sd_max_radps;
  gyro_bias_from_alignment_ = var.maxCoeff() <= sd_max * sd_max;
  if (gyro_bias_from_alignment_) state_.gyro_bias_b_radps = strapdown_.body_rate(state_, w_mean);
  filter_.reset();
  strapdown_.reset_history();
  floor_known_ = false;
  prev_ = sample;
  aligned_ = true;
}

template <typename T>
FootOutput<T> FootNavigator<T>::step(const ImuSample<T>& sample) {
  return step_impl(sample, -1);
}

template <typename T>
FootOutput<T> FootNavigator<T>::step(const ImuSample<T>& sample, bool still_override) {
  return step_impl(sample, still_override ? 1 : 0);
}

template <typename T>
FootOutput<T> FootNavigator<T>::step_impl(const ImuSample<T>& sample, int still_override) {
  ++counters_.samples;
  if (have_input_ && sample.time_us <= last_input_us_) {
    // Repeated or backwards timestamps carry no new interval; the sample is
    // counted and skipped rather than integrated with dt <= 0.
    if (sample.time_us == last_input_us_) {
      ++counters_.zero_dt;
    } else {
      ++counters_.negative_dt;
    }
    FootOutput<T> out = last_out_;
    out.valid = false;
    return out;
  }
  have_input_ = true;
  last_input_us_ = sample.time_us;

  // While the look-ahead fills: no output yet.
  const auto filling = [&sample] {
    FootOutput<T> out;
    out.time_us = sample.time_us;
    out.valid = false;
    return out;
  };
  // The clip repair (when on) releases the sample clip_repair_.delay() back;
  // off, the sample goes on as it is (no copy on the hot path).
  const ImuSample<T>* in = &sample;
  ImuSample<T> repaired;
  if (clip_repair_.enabled()) {
    if (!clip_repair_.push(sample, repaired)) return filling();
    in = &repaired;
  }
  bool still = detector_.push(*in);
  // The detector's window ends at this sample; with a centred window its
  // decision is about the sample `detector_delay_` steps further back, which
  // is processed now. An override is about that same delayed sample (the
  // caller's labels are indexed like the outputs, delay() back).
  if (still_override >= 0) still = still_override != 0;
  const int len = detector_delay_ + 1;
  fifo_[fifo_head_] = *in;
  fifo_head_ = (fifo_head_ + 1) % len;
  if (fifo_count_ < len) ++fifo_count_;
  if (fifo_count_ < len) return filling();
  last_out_ = process(fifo_[fifo_head_], still);
  return last_out_;
}

template <typename T>
bool FootNavigator<T>::aligning(const ImuSample<T>& sample, FootOutput<T>& out) {
  if (out.still) {
    if (align_count_ == 0) {
      align_start_us_ = sample.time_us;
      align_gyro_ref_ = sample.gyro_b_radps;
    }
    align_accel_sum_ += sample.accel_b_mps2;
    align_gyro_sum_ += sample.gyro_b_radps;
    const Vec3<T> dev = sample.gyro_b_radps - align_gyro_ref_;
    align_gyro_dev2_sum_ += dev.cwiseProduct(dev);
    ++align_count_;
    if (sample.time_us - align_start_us_ >= config_.align_us) align(sample);
    prev_ = sample;
    out.state = state_;
    out.aligned = aligned_;
    return true;
  }
  if (align_count_ > 0 && prev_.time_us - align_start_us_ >= config_.align_min_us) {
    // Motion after a short still period: align at its last still sample and
    // navigate this sample from there.
    align(prev_);
    return false;
  }
  align_accel_sum_.setZero();
  align_gyro_sum_.setZero();
  align_gyro_dev2_sum_.setZero();
  align_count_ = 0;
  prev_ = sample;
  out.state = state_;
  return true;
}

template <typename T>
void FootNavigator<T>::restart_after_gap(const ImuSample<T>& sample, FootOutput<T>& out) {
  gap_pending_ = false;
  out.restarted = true;
  ++counters_.gaps;
  state_.pos_n_m += gap_shift_m_;
  state_.vel_n_mps.setZero();
  // Levelled afresh from this standing sample (the state is the one the
  // gap froze, often mid-swing, pitched by tens of degrees), the heading
  // kept: the sensor x axis's horizontal direction then, turned by dyaw.
  const Quat<T> level = level_attitude(sample.accel_b_mps2 - state_.accel_bias_b_mps2);
  const Mat3<T> Cl = level.toRotationMatrix();
  const Mat3<T> C = state_.q_nav_from_body.toRotationMatrix();
  const auto horiz = [](const Mat3<T>& M, int a) { return std::sqrt(M(0, a) * M(0, a) + M(1, a) * M(1, a)); };
  int a = horiz(Cl, 0) > T(0.2) ? 0 : 1;
  if (!(horiz(C, a) > T(0.2))) a = 1 - a;
  const T lh = horiz(Cl, a), h = horiz(C, a);
  const Quat<T> heading = lh > T(0) && h > T(0)
      ? yaw_quat_between<T>(Cl(0, a) / lh, Cl(1, a) / lh, C(0, a) / h, C(1, a) / h)
      : Quat<T>::Identity();
  const Quat<T> turn = quat_from_rotvec(Vec3<T>(T(0), T(0), gap_dyaw_rad_));
  state_.q_nav_from_body = (turn * heading * level).normalized();
  using F = ErrorStateFilter<T>;
  filter_.drop_clone();  // the pose it cloned is not the one the restart continues
  floor_known_ = false;  // it may stand anywhere now
  auto& P = filter_.covariance();
  const T sp = config_.restart_pos_sigma_m, sv = config_.restart_vel_sigma_mps, sy = config_.restart_yaw_sigma_rad;
  for (int i = 0; i < 3; ++i) {
    P(F::kPos + i, F::kPos + i) += sp * sp;
    P(F::kVel + i, F::kVel + i) += sv * sv;
  }
  P(F::kAtt + 2, F::kAtt + 2) += sy * sy;
  const T st = config_.restart_tilt_sigma_rad;
  P(F::kAtt + 0, F::kAtt + 0) += st * st;
  P(F::kAtt + 1, F::kAtt + 1) += st * st;
}

template <typename T>
void FootNavigator<T>::update_in_stance(const ImuSample<T>& sample) {
  const bool rocker = !config_.forefoot_lever_b_m.isZero();
  const Vec3<T> w_b = rocker ? strapdown_.body_rate(state_, sample.gyro_b_radps) : Vec3<T>::Zero();
  const T flat = config_.rocker_flat_rate_radps;
  stance_flat_ = rocker && (stance_flat_ || w_b.squaredNorm() < flat * flat);
  if (stance_flat_) {
    filter_.update_velocity(state_, state_.q_nav_from_body * config_.forefoot_lever_b_m.cross(w_b));
  } else {
    filter_.update_zero_velocity(state_);
  }
  ++counters_.zupts;
  // After the velocity update: the rate with the gyro bias it left.
  if (config_.zero_rate_update) {
    filter_.update_zero_rate(state_, strapdown_.body_rate(state_, sample.gyro_b_radps));
  }
}

template <typename T>
void FootNavigator<T>::stand_on_floor() {
  const T z = state_.pos_n_m.z();
  if (floor_known_ && std::fabs(z - floor_z_m_) <= config_.floor_step_m) {
    filter_.update_height(state_, floor_z_m_, config_.floor_sigma_m);
    return;
  }
  floor_known_ = true;
  floor_z_m_ = z;
}

template <typename T>
FootOutput<T> FootNavigator<T>::process(const ImuSample<T>& sample, bool still) {
  FootOutput<T> out;
  out.time_us = sample.time_us;
  out.valid = true;
  out.still = still;
  out.event = segmenter_.update(out.still, sample.time_us);
  out.in_stance = segmenter_.in_stance();
  if (!aligned_ && aligning(sample, out)) return out;
  if (gap_pending_ && sample.time_us > gap_after_us_) {
    // Back from the gap but moving (a still flag alone can be a mid-swing
    // dip): nothing to start from until it stands. The frozen state is no
    // estimate of where the foot is: the output is not valid.
    if (out.in_stance) {
      restart_after_gap(sample, out);
    } else {
      out.valid = false;
    }
    prev_ = sample;
    out.state = state_;
    out.aligned = true;
    return out;
  }
  const T dt_s = T(sample.time_us - prev_.time_us) * T(1e-6);
  const Vec3<T> f_n = strapdown_.propagate(state_, prev_, sample, dt_s);
  filter_.predict(f_n, state_.q_nav_from_body, dt_s);
  if (out.in_stance) update_in_stance(sample);
  if (out.event == StanceEvent::kStanceStart && config_.floor_step_m > T(0)) stand_on_floor();
  if (!out.in_stance) stance_flat_ = false;
  prev_ = sample;
  out.state = state_;
  out.aligned = true;
  return out;
}

template <typename T>
void FootNavigator<T>::note_gap(const Vec3<T>& shift_m, T dyaw_rad) {
  clip_repair_.drop_open_runs();
  gap_pending_ = true;
  gap_after_us_ = last_input_us_;
  gap_shift_m_ = shift_m;
  gap_dyaw_rad_ = dyaw_rad;
}

template <typename T>
void FootNavigator<T>::note_time_rebase() {
  have_input_ = false;
  gap_after_us_ = INT64_MIN;
  // The stance timing measured durations on the old clock.
  segmenter_.reset();
}

template <typename T>
void FootNavigator<T>::restart_from(const NavState<T>& good, const typename ErrorStateFilter<T>::Cov& good_P) {
  state_ = good;
  state_.vel_n_mps.setZero();
  // The good covariance keeps what the stances taught the filter about its
  // biases and tilt (re-initialised, the restarted foot re-learned them and
  // ended 2.6 m off after 30 m in NumericGuard's test).
  filter_.covariance() = good_P;
  filter_.drop_clone();
  strapdown_.reset_history();
  note_gap(Vec3<T>::Zero(), T(0));
}

template class FootNavigator<float>;
template class FootNavigator<double>;

}  // namespace magstride
