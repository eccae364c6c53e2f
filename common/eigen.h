// The one door through which magstride includes Eigen.
//
// Target builds (MAGSTRIDE_TARGET) and tests that wrap a filter step
// (MAGSTRIDE_EIGEN_NO_MALLOC) define EIGEN_NO_MALLOC so that any hidden dynamic
// allocation inside Eigen fails loudly instead of reaching the heap. Only
// fixed-size types are used in common/, so nothing legitimate allocates.
#pragma once

#if defined(MAGSTRIDE_TARGET) || defined(MAGSTRIDE_EIGEN_NO_MALLOC)
#ifndef EIGEN_NO_MALLOC
#define EIGEN_NO_MALLOC
#endif
#endif

#if defined(MAGSTRIDE_TARGET)
// No iostream, no assert machinery on the MCU.
#ifndef EIGEN_NO_DEBUG
#define EIGEN_NO_DEBUG
#endif
#ifndef EIGEN_NO_IO
#define EIGEN_NO_IO
#endif
#endif

#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/Cholesky>

namespace magstride {

template <typename T> using Vec3 = Eigen::Matrix<T, 3, 1>;
template <typename T> using Mat3 = Eigen::Matrix<T, 3, 3>;
template <typename T> using Quat = Eigen::Quaternion<T>;

template <typename T>
inline Mat3<T> skew(const Vec3<T>& v) {
  Mat3<T> m;
  m << T(0), -v.z(), v.y(),
       v.z(), T(0), -v.x(),
       -v.y(), v.x(), T(0);
  return m;
}

// Rotation vector -> unit quaternion, exact for any angle, with a series
// for small angles so that float keeps its precision near zero.
template <typename T>
inline Quat<T> quat_from_rotvec(const Vec3<T>& rv) {
  const T angle = rv.norm();
  const T half = T(0.5) * angle;
  T s;  // sin(half)/angle
  if (angle < T(1e-4)) {
    s = T(0.5) - angle * angle / T(48);
  } else {
    s = std::sin(half) / angle;
  }
  return Quat<T>(std::cos(half), s * rv.x(), s * rv.y(), s * rv.z());
}

// The rotation that takes unit vector a onto unit vector b: the closed form
// of Eigen's Quaternion::FromTwoVectors (whose opposite-vector branch runs a
// JacobiSVD that allocates), with a fixed axis for the opposite case.
template <typename T>
inline Quat<T> quat_from_two_unit_vectors(const Vec3<T>& a, const Vec3<T>& b) {
  const T c = a.dot(b);
  if (c < T(-1) + T(1e-6)) {
    Vec3<T> axis = a.cross(Vec3<T>::UnitX());
    if (axis.squaredNorm() < T(1e-6)) axis = a.cross(Vec3<T>::UnitY());
    axis.normalize();
    return Quat<T>(T(0), axis.x(), axis.y(), axis.z());
  }
  const Vec3<T> axis = a.cross(b);
  const T s = std::sqrt((T(1) + c) * T(2));
  const Vec3<T> v = axis / s;
  return Quat<T>(s * T(0.5), v.x(), v.y(), v.z());
}

}  // namespace magstride
