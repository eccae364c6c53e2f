// A truncated Taylor number: value and first and second time derivatives.
// Evaluating a foot trajectory with Jet2 gives velocity and acceleration that
// are the exact derivatives of the position (no finite differences), so ideal
// simulated sensors integrate back to the truth.
#pragma once

#include <cmath>

namespace magstride::sim {

struct Jet2 {
  double v = 0.0, d = 0.0, dd = 0.0;
  Jet2() = default;
  Jet2(double value) : v(value) {}  // NOLINT: constants promote implicitly
  Jet2(double value, double d1, double d2) : v(value), d(d1), dd(d2) {}
};

inline Jet2 operator+(Jet2 a, Jet2 b) { return {a.v + b.v, a.d + b.d, a.dd + b.dd}; }
inline Jet2 operator-(Jet2 a, Jet2 b) { return {a.v - b.v, a.d - b.d, a.dd - b.dd}; }
inline Jet2 operator-(Jet2 a) { return {-a.v, -a.d, -a.dd}; }
inline Jet2 operator*(Jet2 a, Jet2 b) {
  return {a.v * b.v, a.d * b.v + a.v * b.d, a.dd * b.v + 2.0 * a.d * b.d + a.v * b.dd};
}
inline Jet2& operator+=(Jet2& a, Jet2 b) { return a = a + b; }
inline Jet2 sin(Jet2 a) {
  const double s = std::sin(a.v), c = std::cos(a.v);
  return {s, c * a.d, c * a.dd - s * a.d * a.d};
}
inline Jet2 cos(Jet2 a) {
  const double s = std::sin(a.v), c = std::cos(a.v);
  return {c, -s * a.d, -s * a.dd - c * a.d * a.d};
}

struct JVec3 {
  Jet2 x, y, z;
};
inline JVec3 operator+(const JVec3& a, const JVec3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline JVec3 operator-(const JVec3& a, const JVec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline JVec3 operator*(Jet2 s, const JVec3& a) { return {s * a.x, s * a.y, s * a.z}; }

// Row-major 3x3 of jets.
struct JMat3 {
  Jet2 m[3][3];
  JVec3 operator*(const JVec3& a) const {
    return {m[0][0] * a.x + m[0][1] * a.y + m[0][2] * a.z,
            m[1][0] * a.x + m[1][1] * a.y + m[1][2] * a.z,
            m[2][0] * a.x + m[2][1] * a.y + m[2][2] * a.z};
  }
  JMat3 operator*(const JMat3& b) const {
    JMat3 r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r.m[i][j] = m[i][0] * b.m[0][j] + m[i][1] * b.m[1][j] + m[i][2] * b.m[2][j];
    return r;
  }
};

inline JMat3 rot_x(Jet2 a) {
  JMat3 r;
  const Jet2 c = cos(a), s = sin(a);
  r.m[0][0] = 1.0; r.m[1][1] = c; r.m[1][2] = -s; r.m[2][1] = s; r.m[2][2] = c;
  return r;
}
inline JMat3 rot_y(Jet2 a) {
  JMat3 r;
  const Jet2 c = cos(a), s = sin(a);
  r.m[0][0] = c; r.m[0][2] = s; r.m[1][1] = 1.0; r.m[2][0] = -s; r.m[2][2] = c;
  return r;
}
inline JMat3 rot_z(Jet2 a) {
  JMat3 r;
  const Jet2 c = cos(a), s = sin(a);
  r.m[0][0] = c; r.m[0][1] = -s; r.m[1][0] = s; r.m[1][1] = c; r.m[2][2] = 1.0;
  return r;
}

}  // namespace magstride::sim
