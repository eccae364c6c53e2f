#include "common/field/tabulated_field.h"

#include <cmath>

namespace magstride {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

template <typename T>
TabulatedField<T>::TabulatedField(const FieldCalibration* cal, T min_range_m)
    : cal_(cal), min_range_m_(min_range_m) {
  for (int d = 0; d < cal->dipole_count; ++d) {
    const CalibrationDipole& c = cal->dipoles[d];
    const Vec3<T> m(T(c.moment_Am2[0]), T(c.moment_Am2[1]), T(c.moment_Am2[2]));
    const Vec3<T> p(T(c.centre_m[0]), T(c.centre_m[1]), T(c.centre_m[2]));
    dipoles_.add(DipoleField<T>(m, p, min_range_m));
  }
}

template <typename T>
Vec3<T> TabulatedField<T>::node_position(const FieldCalibration& cal, int ir, int it, int ip) {
  const T u0 = std::log(T(cal.r_min_m));
  const T du = (std::log(T(cal.r_max_m)) - u0) / T(cal.n_r - 1);
  const T r = std::exp(u0 + du * T(ir));
  const T theta = T(kPi) * T(it) / T(cal.n_theta - 1);
  const T phi = T(2.0 * kPi) * T(ip) / T(cal.n_phi);
  return Vec3<T>(r * std::sin(theta) * std::cos(phi), r * std::sin(theta) * std::sin(phi),
                 r * std::cos(theta));
}

template <typename T>
FieldSample<T> TabulatedField<T>::evaluate(const Vec3<T>& r_m) const {
  FieldSample<T> out;
  if (cal_ == nullptr) return out;
  const T d2 = r_m.squaredNorm();
  if (!(d2 >= min_range_m_ * min_range_m_)) return out;  // also rejects NaN
  if (cal_->dipole_count > 0) {
    out = dipoles_.evaluate(r_m);
    if (!out.valid) return out;
  } else {
    out.valid = true;
  }
  const FieldCalibration& c = *cal_;
  if (!c.has_grid()) return out;
  const T r = std::sqrt(d2);
  if (!(r >= T(c.r_min_m) && r <= T(c.r_max_m))) return out;

  // Continuous grid coordinates.
  const T u0 = std::log(T(c.r_min_m));
  const T du = (std::log(T(c.r_max_m)) - u0) / T(c.n_r - 1);
  const T dtheta = T(kPi) / T(c.n_theta - 1);
  const T dphi = T(2.0 * kPi) / T(c.n_phi);
  const T cos_theta = std::fmin(T(1), std::fmax(T(-1), r_m.z() / r));
  const T theta = std::acos(cos_theta);
  T phi = std::atan2(r_m.y(), r_m.x());
  if (phi < T(0)) phi += T(2.0 * kPi);

  const T gu = (std::log(r) - u0) / du;
  const T gt = theta / dtheta;
  const T gp = phi / dphi;
  int ir = static_cast<int>(std::floor(gu));
  int it = static_cast<int>(std::floor(gt));
  int ip = static_cast<int>(std::floor(gp));
  ir = ir < 0 ? 0 : (ir > c.n_r - 2 ? c.n_r - 2 : ir);
  it = it < 0 ? 0 : (it > c.n_theta - 2 ? c.n_theta - 2 : it);
  ip = ip < 0 ? 0 : (ip > c.n_phi - 1 ? c.n_phi - 1 : ip);
  const int ip1 = ip + 1 == c.n_phi ? 0 : ip + 1;  // phi wraps
  const T fu = gu - T(ir), ft = gt - T(it), fp = gp - T(ip);

  Vec3<T> s = Vec3<T>::Zero(), ds_du = Vec3<T>::Zero(), ds_dt = Vec3<T>::Zero(),
          ds_dp = Vec3<T>::Zero();
  for (int a = 0; a < 2; ++a) {
    const T wu = a ? fu : T(1) - fu, su = a ? T(1) : T(-1);
    for (int b = 0; b < 2; ++b) {
      const T wt = b ? ft : T(1) - ft, st = b ? T(1) : T(-1);
      for (int e = 0; e < 2; ++e) {
        const T wp = e ? fp : T(1) - fp, sp = e ? T(1) : T(-1);
        const float* v = c.grid_uT_m3[c.node_index(ir + a, it + b, e ? ip1 : ip)];
        const Vec3<T> node{static_cast<T>(v[0]), static_cast<T>(v[1]), static_cast<T>(v[2])};
        s += (wu * wt * wp) * node;
        ds_du += (su * wt * wp) * node;
        ds_dt += (wu * st * wp) * node;
        ds_dp += (wu * wt * sp) * node;
      }
    }
  }
  // Per unit of the coordinates, then to Cartesian.
  ds_du /= du;
  ds_dt /= dtheta;
  ds_dp /= dphi;
  const T sin_theta = std::sin(theta);
  const T cos_phi = std::cos(phi), sin_phi = std::sin(phi);
  const Vec3<T> r_hat = r_m / r;
  const Vec3<T> theta_hat(cos_theta * cos_phi, cos_theta * sin_phi, -sin_theta);
  const Vec3<T> phi_hat(-sin_phi, cos_phi, T(0));
  Mat3<T> ds_dr = ds_du * (r_hat.transpose() / r) + ds_dt * (theta_hat.transpose() / r);
  if (sin_theta > T(1e-6)) ds_dr += ds_dp * (phi_hat.transpose() / (r * sin_theta));

  const T inv_r3 = T(1) / (d2 * r);
  out.field_uT += inv_r3 * s;
  out.d_field_d_pos += inv_r3 * ds_dr - (T(3) * inv_r3 / r) * (s * r_hat.transpose());
  out.tabulated = true;
  return out;
}

template class TabulatedField<float>;
template class TabulatedField<double>;

}  // namespace magstride
