// The calibrated magnet field from the bench blob: the fitted dipoles plus the
// tabulated residual they miss, trilinear in (ln r, theta, phi) on the blob's
// spherical grid (common/field/calibration_blob.h has the layout and why).
//
// With s = |r|^3 (B - B_dipoles) interpolated on the grid:
//   B(r) = sum_k B_k(r) + s(r) / |r|^3
//   dB/dr = sum_k dB_k/dr + (ds/dr) / |r|^3 - 3 s r' / |r|^5
// and ds/dr from the cell's trilinear weights by the chain rule through the
// spherical coordinates:
//   grad ln r = r_hat / |r|,  grad theta = theta_hat / |r|,
//   grad phi = phi_hat / (|r| sin theta)
// (the phi term is dropped within 1e-6 of the axis, where the grid's pole row
// has one value for every phi). Outside [r_min, r_max] the residual is zero:
// the dipoles are all the bench could vouch for there, and `tabulated` says so.
// Bounded time: a constant number of operations, no search.
#pragma once

#include "common/field/calibration_blob.h"
#include "common/field/dipole_field.h"

namespace magstride {

template <typename T>
class TabulatedField {
 public:
  TabulatedField() = default;
  // Keeps a pointer: `cal` must outlive the field (on the MCU it is a static).
  explicit TabulatedField(const FieldCalibration* cal, T min_range_m = T(0.03));

  FieldSample<T> evaluate(const Vec3<T>& r_m) const;

  // The grid's node position (magnet frame), for the host that fills it.
  static Vec3<T> node_position(const FieldCalibration& cal, int ir, int it, int ip);

 private:
  const FieldCalibration* cal_ = nullptr;
  MultiDipoleField<T> dipoles_;
  T min_range_m_ = T(0.03);
};

extern template class TabulatedField<float>;
extern template class TabulatedField<double>;

}  // namespace magstride
