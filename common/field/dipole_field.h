// Magnet field models for the relative-pose fit, with analytic derivatives.
//
// Point dipole of moment m [A m^2] at the origin, observed at r [m]:
//   B(r) = k (3 (m.r) r / |r|^5 - m / |r|^3),    k = mu0/(4 pi) * 1e6  [uT]
// Derivative with respect to the observation point (derivation: the product
// rule on both terms, d|r|^-n/dr = -n r'/|r|^(n+2)):
//   dB/dr = 3k/|r|^5 ( r m' + m r' + (m.r) I - 5 (m.r) r r'/|r|^2 )
// which is symmetric (B is a gradient field in free space). The derivative
// with respect to the moment is linear: dB/dm = k (3 r r'/|r|^5 - I/|r|^3).
// tests/unit/field_test.cpp checks both against central differences in double,
// near the axis, near the equator and at the closest range the fit accepts.
//
// Below min_range_m the model is not evaluated (it is singular at the
// dipole, and the finite magnet is not a dipole there): valid() is false and
// the fit must reject the sample.
#pragma once

#include <cstdint>

#include "common/eigen.h"

namespace magstride {

template <typename T>
struct FieldSample {
  Vec3<T> field_uT = Vec3<T>::Zero();
  Mat3<T> d_field_d_pos = Mat3<T>::Zero();  // d B / d r  [uT/m]
  bool valid = false;
  bool tabulated = false;  // a tabulated correction contributed (TabulatedField)
};

template <typename T>
class DipoleField {
 public:
  static constexpr T kMu0Over4PiMicro = T(0.1);  // mu0/(4 pi) = 1e-7, times 1e6 for uT

  DipoleField() = default;
  DipoleField(const Vec3<T>& moment_Am2, const Vec3<T>& centre_m, T min_range_m = T(0.03))
      : moment_Am2_(moment_Am2), centre_m_(centre_m), min_range_m_(min_range_m) {}

  // r_m: the observation point in the magnet's frame.
  FieldSample<T> evaluate(const Vec3<T>& r_m) const;
  // d B / d m at r (for fitting the moment in calibration).
  Mat3<T> d_field_d_moment(const Vec3<T>& r_m) const;

  const Vec3<T>& moment() const { return moment_Am2_; }
  const Vec3<T>& centre() const { return centre_m_; }

 private:
  Vec3<T> moment_Am2_ = Vec3<T>::Zero();
  Vec3<T> centre_m_ = Vec3<T>::Zero();
  T min_range_m_ = T(0.03);
};

// A sum of up to kMaxDipoles dipoles (parameters from a calibration): fixed
// capacity, no allocation.
template <typename T>
class MultiDipoleField {
 public:
  static constexpr int kMaxDipoles = 8;

  // Returns false (and adds nothing) when full.
  bool add(const DipoleField<T>& d);
  int size() const { return count_; }
  FieldSample<T> evaluate(const Vec3<T>& r_m) const;

 private:
  DipoleField<T> dipoles_[kMaxDipoles];
  int count_ = 0;
};

extern template class DipoleField<float>;
extern template class DipoleField<double>;
extern template class MultiDipoleField<float>;
extern template class MultiDipoleField<double>;

}  // namespace magstride
