#include "common/relpose/relpose_reading_instant.h"

namespace magstride {

template <typename T>
T ReadingInstant<T>::back_fraction(int64_t time_us, int32_t mag_age_us) const {
  T f = T(0);
  // The step's length in unsigned arithmetic, exact when later: a foot may
  // restart across a gap from any stamp (the sample screen passes one near
  // INT64_MIN, then the stream's), where the int64 difference overflows.
  const bool later = time_us > prev_time_us_;
  const uint64_t dt_us = static_cast<uint64_t>(time_us) - static_cast<uint64_t>(prev_time_us_);
  if (have_prev_ && mag_age_us > 0 && later) {
    f = T(mag_age_us) / T(dt_us);
    if (f > T(1)) f = T(1);
  }
  return f;
}

template <typename T>
void ReadingInstant<T>::pose_back(int foot, const NavState<T>& now, T f, Vec3<T>& pos, Mat3<T>& C) const {
  if (!(f > T(0))) {
    pos = now.pos_n_m;
    C = now.q_nav_from_body.toRotationMatrix();
    return;
  }
  pos = now.pos_n_m + f * (prev_pos_m_[foot] - now.pos_n_m);
  // nlerp: one step turns a foot by at most ~0.04 rad, where it equals slerp
  // to 1e-4 of the angle.
  const Quat<T>& a = now.q_nav_from_body;
  Quat<T> b = prev_q_[foot];
  if (a.dot(b) < T(0)) b.coeffs() = -b.coeffs();
  Quat<T> q;
  q.coeffs() = (T(1) - f) * a.coeffs() + f * b.coeffs();
  C = q.normalized().toRotationMatrix();
}

template <typename T>
RelPoseSample<T> ReadingInstant<T>::sample(const NavState<T>& left, const NavState<T>& right, T back_fraction,
                                           const Vec3<T>& mag_uT) const {
  RelPoseSample<T> s;
  Vec3<T> pR, pL;
  Mat3<T> CR, CL;
  pose_back(1, right, back_fraction, pR, CR);
  pose_back(0, left, back_fraction, pL, CL);
  s.sensor_pos_n_m = pR + CR * config_.magnetometer_pos_right_body_m;
  s.C_nav_from_sensor = CR;
  s.magnet_pos_n_m = pL + CL * config_.magnet_pos_left_body_m;
  s.C_nav_from_magnet = CL * config_.C_left_body_from_magnet;
  s.field_uT = mag_uT;
  return s;
}

template <typename T>
void ReadingInstant<T>::record(int64_t time_us, const NavState<T>& left, const NavState<T>& right) {
  have_prev_ = true;
  prev_time_us_ = time_us;
  prev_pos_m_[0] = left.pos_n_m;
  prev_q_[0] = left.q_nav_from_body;
  prev_pos_m_[1] = right.pos_n_m;
  prev_q_[1] = right.q_nav_from_body;
}

template <typename T>
void ReadingInstant<T>::follow(int foot, const NavState<T>& before, const NavState<T>& after) {
  prev_pos_m_[foot] += after.pos_n_m - before.pos_n_m;
  prev_q_[foot] = (after.q_nav_from_body * before.q_nav_from_body.conjugate() * prev_q_[foot]).normalized();
}

template class ReadingInstant<float>;
template class ReadingInstant<double>;

}  // namespace magstride
