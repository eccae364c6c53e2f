// The bench's model of what its magnetometer reads (host side, double):
//   b = A R B_m(p) + h
//   B_m(p) = sum_k dipole(m_k, p - c_k)   the magnet's field, magnet frame
//   R       rig rotation sensor_from_magnet (identity when the rig keeps it)
//   A = I + E, E symmetric and traceless  the bench sensor's soft iron; its
//           isotropic part is a gain that only a reference field can tell
//           from |m| (none at the bench), so it stays lumped into the moments
//   h       the sensor's offset plus the Earth's field (constant: the sensor
//           does not move, the magnet does)
// Templated on the scalar so that Ceres' Jets evaluate the same code.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>

namespace magstride::calib {

template <typename S>
Eigen::Matrix<S, 3, 1> dipole_field_uT(const S* moment, const S* centre, const Eigen::Vector3d& p) {
  const Eigen::Matrix<S, 3, 1> r(S(p.x()) - centre[0], S(p.y()) - centre[1], S(p.z()) - centre[2]);
  const Eigen::Matrix<S, 3, 1> m(moment[0], moment[1], moment[2]);
  const S d2 = r.squaredNorm();
  using std::sqrt;
  const S d = sqrt(d2);
  const S inv_d3 = S(1) / (d2 * d);
  return S(0.1) * (S(3) * m.dot(r) * inv_d3 / d2 * r - inv_d3 * m);  // mu0/4pi * 1e6
}

// E from its five free entries (xx, yy, xy, xz, yz); zz = -xx - yy.
template <typename S>
Eigen::Matrix<S, 3, 3> soft_iron_from(const S* e) {
  Eigen::Matrix<S, 3, 3> A;
  A << S(1) + e[0], e[2], e[3],
       e[2], S(1) + e[1], e[4],
       e[3], e[4], S(1) - e[0] - e[1];
  return A;
}

struct Dipole {
  Eigen::Vector3d moment_Am2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();
};

struct MagnetModel {
  std::vector<Dipole> dipoles;
  Eigen::Vector3d offset_uT = Eigen::Vector3d::Zero();
  double soft_iron[5] = {0, 0, 0, 0, 0};

  Eigen::Matrix3d A() const { return soft_iron_from(soft_iron); }
  Eigen::Vector3d magnet_field_uT(const Eigen::Vector3d& p_m) const {
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (const Dipole& d : dipoles) b += dipole_field_uT(d.moment_Am2.data(), d.centre_m.data(), p_m);
    return b;
  }
  // What the bench sensor would read.
  Eigen::Vector3d reading_uT(const Eigen::Vector3d& p_m, const Eigen::Matrix3d& R) const {
    return A() * (R * magnet_field_uT(p_m)) + offset_uT;
  }
  // The magnet-frame field from a reading (inverse of reading_uT).
  Eigen::Vector3d magnet_field_from_reading(const Eigen::Vector3d& b, const Eigen::Matrix3d& R) const {
    return R.transpose() * A().inverse() * (b - offset_uT);
  }
};

}  // namespace magstride::calib
