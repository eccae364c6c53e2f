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
#include <cstdint>
#include <cstring>
#include <type_traits>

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

// sin and cos by their Taylor series, for |x| <= 0.8: the same additions and
// multiplications on every target, so the MCU, the posix build and the
// evaluation get the same bits (libm's sinf/cosf differ in the last bit
// between newlib and glibc). Truncation below 3e-14 at |x| = 0.8.
template <typename T>
inline void sin_cos_series(T x, T& s, T& c) {
  const T x2 = x * x;
  s = x * (T(1) - x2 / T(6) * (T(1) - x2 / T(20) * (T(1) - x2 / T(42) * (T(1) - x2 / T(72) *
          (T(1) - x2 / T(110) * (T(1) - x2 / T(156) * (T(1) - x2 / T(210))))))));
  c = T(1) - x2 / T(2) * (T(1) - x2 / T(12) * (T(1) - x2 / T(30) * (T(1) - x2 / T(56) *
          (T(1) - x2 / T(90) * (T(1) - x2 / T(132) * (T(1) - x2 / T(182) * (T(1) - x2 / T(240))))))));
}

// Rotation vector -> unit quaternion, for any angle; the series above up to
// 1.6 rad (every per-sample rotation, every correction), libm beyond.
template <typename T>
inline Quat<T> quat_from_rotvec(const Vec3<T>& rv) {
  const T angle = rv.norm();
  const T half = T(0.5) * angle;
  T s, c;  // sin(half)/angle, cos(half)
  if (angle < T(1e-4)) {
    s = T(0.5) - angle * angle / T(48);
    c = T(1) - half * half / T(2);
  } else if (half <= T(0.8)) {
    T sh;
    sin_cos_series(half, sh, c);
    s = sh / angle;
  } else {
    s = std::sin(half) / angle;
    c = std::cos(half);
  }
  return Quat<T>(c, s * rv.x(), s * rv.y(), s * rv.z());
}

// Unit quaternion -> rotation vector, the inverse of quat_from_rotvec, with
// atan's series where |v|/w <= 0.25 (rotations up to 28 deg) for the same
// reason.
template <typename T>
inline Vec3<T> rotvec_from_quat(Quat<T> q) {
  if (q.w() < T(0)) q.coeffs() = -q.coeffs();
  const Vec3<T> v = q.vec();
  const T n = v.norm();
  if (n < T(1e-12)) return T(2) * v;
  T angle;
  if (n <= T(0.25) * q.w()) {
    const T x = n / q.w(), x2 = x * x;
    T a = T(0);
    for (int k = 10; k >= 0; --k) a = T(1) / T(2 * k + 1) - x2 * a;  // atan(x)/x
    angle = T(2) * x * a;
  } else {
    angle = T(2) * std::atan2(n, q.w());
  }
  return (angle / n) * v;
}

// atan2 from the series of atan on |t| <= tan(pi/8) after octant reduction:
// the same bits on every target (the headings in the frames use it).
template <typename T>
inline T atan2_det(T y, T x) {
  const T kPi = T(3.14159265358979323846);
  const T ax = std::fabs(x), ay = std::fabs(y);
  if (ax == T(0) && ay == T(0)) return T(0);
  const bool swap = ay > ax;
  T t = swap ? ax / ay : ay / ax;  // in [0, 1]
  T base = T(0);
  if (t > T(0.41421356237309503)) {  // atan(t) = pi/4 + atan((t - 1)/(t + 1))
    t = (t - T(1)) / (t + T(1));
    base = kPi / T(4);
  }
  const T t2 = t * t;
  T a = T(0);
  for (int k = 15; k >= 0; --k) a = T(1) / T(2 * k + 1) - t2 * a;
  T r = base + t * a;             // atan(min/max) in [0, pi/4]
  if (swap) r = kPi / T(2) - r;   // atan(ay/ax) in [0, pi/2]
  if (x < T(0)) r = kPi - r;
  return y < T(0) ? -r : r;
}

// log2 and 2^y by series in + and x, the binary exponent taken from and
// put into the bits directly (not libm's frexp/ldexp, whose float paths
// differ between newlib and glibc): the same bits on every target (the
// detector's motion-following threshold histograms and places its threshold
// with them). log2_det(x) for finite x > 0: the mantissa is brought into
// [1/sqrt2, sqrt2) and log2(m) = 2/ln2 atanh(z), z = (m-1)/(m+1),
// |z| <= 0.172, series to z^13 (truncation 1e-11). exp2_det(y) for |y| < 120:
// 2^(y - floor y) by its Taylor series to the 14th power (truncation
// 4e-15), times 2^floor(y).
namespace detail {
template <typename T>
struct FloatBits {
  using U = std::conditional_t<sizeof(T) == 4, uint32_t, uint64_t>;
  static constexpr int kMantissa = sizeof(T) == 4 ? 23 : 52;
  static constexpr int kBias = sizeof(T) == 4 ? 127 : 1023;
  static U bits(T x) {
    U u;
    std::memcpy(&u, &x, sizeof u);
    return u;
  }
  static T value(U u) {
    T x;
    std::memcpy(&x, &u, sizeof x);
    return x;
  }
};
}  // namespace detail

template <typename T>
inline T log2_det(T x) {
  using B = detail::FloatBits<T>;
  using U = typename B::U;
  const bool scaled = x < T(1e-30);  // subnormal or tiny: normalise first (exact)
  if (scaled) x *= T(1e30) * T(1e5);
  const U u = B::bits(x);
  const U exp_mask = (U(1) << (8 * sizeof(T) - 1 - B::kMantissa)) - 1;
  int e = int((u >> B::kMantissa) & exp_mask) - B::kBias;  // x = m 2^e, m in [1, 2)
  T m = B::value((u & ((U(1) << B::kMantissa) - 1)) | (U(B::kBias) << B::kMantissa));
  if (m > T(1.41421356237309505)) {
    m *= T(0.5);
    ++e;
  }
  const T z = (m - T(1)) / (m + T(1)), z2 = z * z;
  T a = T(0);
  for (int k = 6; k >= 0; --k) a = T(1) / T(2 * k + 1) + z2 * a;
  T r = T(e) + T(2.8853900817779268) * z * a;  // 2/ln2
  if (scaled) r -= T(116.26748332105768);  // log2(1e35)
  return r;
}

template <typename T>
inline T exp2_det(T y) {
  using B = detail::FloatBits<T>;
  const T n = std::floor(y);
  const T f = (y - n) * T(0.69314718055994531);  // ln2, f in [0, 0.694)
  T a = T(1);
  for (int k = 14; k >= 1; --k) a = T(1) + f / T(k) * a;
  const int ni = int(n);
  const int lo = 1 - B::kBias, hi = B::kBias;  // normal exponents
  if (ni < lo || ni > hi) return std::ldexp(a, ni);
  return a * B::value(typename B::U(ni + B::kBias) << B::kMantissa);
}

// The rotation about +z that turns the horizontal unit direction `from` onto
// `to` (both (x, y), unit), by half-angle formulas: no trigonometry.
template <typename T>
inline Quat<T> yaw_quat_between(T from_x, T from_y, T to_x, T to_y) {
  const T c = from_x * to_x + from_y * to_y;
  const T s = from_x * to_y - from_y * to_x;
  const T ch = std::sqrt(std::fmax(T(0), (T(1) + c) * T(0.5)));
  T sh = std::sqrt(std::fmax(T(0), (T(1) - c) * T(0.5)));
  if (s < T(0)) sh = -sh;
  return Quat<T>(ch, T(0), T(0), sh);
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
