#include "common/field/dipole_field.h"

#include <cmath>

namespace magstride {

template <typename T>
FieldSample<T> DipoleField<T>::evaluate(const Vec3<T>& r_m) const {
  FieldSample<T> out;
  const Vec3<T> r = r_m - centre_m_;
  const T d2 = r.squaredNorm();
  if (!(d2 >= min_range_m_ * min_range_m_)) return out;  // also rejects NaN
  const T d = std::sqrt(d2);
  const T inv_d3 = T(1) / (d2 * d);
  const T inv_d5 = inv_d3 / d2;
  const T mr = moment_Am2_.dot(r);
  const T k = kMu0Over4PiMicro;
  out.field_uT = k * (T(3) * mr * inv_d5 * r - inv_d3 * moment_Am2_);
  Mat3<T> J = r * moment_Am2_.transpose() + moment_Am2_ * r.transpose();
  J.diagonal().array() += mr;
  J -= (T(5) * mr / d2) * (r * r.transpose());
  out.d_field_d_pos = (T(3) * k * inv_d5) * J;
  out.valid = true;
  return out;
}

template <typename T>
Mat3<T> DipoleField<T>::d_field_d_moment(const Vec3<T>& r_m) const {
  const Vec3<T> r = r_m - centre_m_;
  const T d2 = r.squaredNorm();
  const T d = std::sqrt(d2);
  const T inv_d3 = T(1) / (d2 * d);
  Mat3<T> J = (T(3) * inv_d3 / d2) * (r * r.transpose());
  J.diagonal().array() -= inv_d3;
  return kMu0Over4PiMicro * J;
}

template <typename T>
bool MultiDipoleField<T>::add(const DipoleField<T>& d) {
  if (count_ >= kMaxDipoles) return false;
  dipoles_[count_++] = d;
  return true;
}

template <typename T>
FieldSample<T> MultiDipoleField<T>::evaluate(const Vec3<T>& r_m) const {
  FieldSample<T> out;
  out.valid = count_ > 0;
  for (int i = 0; i < count_; ++i) {
    const FieldSample<T> s = dipoles_[i].evaluate(r_m);
    if (!s.valid) {
      out.valid = false;
      return out;
    }
    out.field_uT += s.field_uT;
    out.d_field_d_pos += s.d_field_d_pos;
  }
  return out;
}

template class DipoleField<float>;
template class DipoleField<double>;
template class MultiDipoleField<float>;
template class MultiDipoleField<double>;

}  // namespace magstride
