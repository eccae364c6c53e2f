#include "tools/sim/magnetics.h"

#include <cmath>

namespace magstride::sim {

namespace {
constexpr double kMu0Over4Pi = 1e-7;
}

Eigen::Vector3d dipole_field_uT(const Eigen::Vector3d& m, const Eigen::Vector3d& r) {
  const double d = r.norm();
  if (d < 1e-6) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d u = r / d;
  return 1e6 * kMu0Over4Pi * (3.0 * u * u.dot(m) - m) / (d * d * d);
}

double CylinderMagnet::moment_Am2() const {
  const double volume = M_PI * 0.25 * diameter_m * diameter_m * height_m;
  return remanence_T * volume / (4e-7 * M_PI);
}

void CylinderMagnet::build() {
  points_.clear();
  moments_.clear();
  // Equal-area rings (cell centres at the ring's area centroid radius), equal
  // layers; each cell's dipole carries its volume's share of the moment.
  const double R = 0.5 * diameter_m;
  const double m_total = moment_Am2();
  const int cells = radial_rings * angular_cells * axial_layers;
  for (int ir = 0; ir < radial_rings; ++ir) {
    const double r0 = R * std::sqrt(double(ir) / radial_rings);
    const double r1 = R * std::sqrt(double(ir + 1) / radial_rings);
    const double rc = (2.0 / 3.0) * (r1 * r1 * r1 - r0 * r0 * r0) / (r1 * r1 - r0 * r0);
    for (int ia = 0; ia < angular_cells; ++ia) {
      const double a = (ia + 0.5 + 0.5 * (ir % 2)) * 2.0 * M_PI / angular_cells;
      for (int iz = 0; iz < axial_layers; ++iz) {
        const double z = -0.5 * height_m + (iz + 0.5) * height_m / axial_layers;
        points_.emplace_back(rc * std::cos(a), rc * std::sin(a), z);
        moments_.push_back(m_total / cells);
      }
    }
  }
}

Eigen::Vector3d CylinderMagnet::field_uT(const Eigen::Vector3d& r) const {
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < points_.size(); ++i) {
    b += dipole_field_uT(Eigen::Vector3d(0, 0, moments_[i]), r - points_[i]);
  }
  return b;
}

void MagneticWorld::set_earth(double total_uT, double inclination_deg, double declination_deg) {
  const double inc = inclination_deg * M_PI / 180.0, dec = declination_deg * M_PI / 180.0;
  const double h = total_uT * std::cos(inc);
  earth_enu_uT = Eigen::Vector3d(h * std::sin(dec), h * std::cos(dec), -total_uT * std::sin(inc));
}

void MagneticWorld::add_anomalies(const std::vector<Eigen::Vector3d>& floor_points,
                                  double spacing_m, double lo_uT, double hi_uT, Rng& rng) {
  double since = spacing_m;
  for (size_t i = 1; i < floor_points.size(); ++i) {
    since += (floor_points[i] - floor_points[i - 1]).head<2>().norm();
    if (since < spacing_m) continue;
    since = 0.0;
    const double depth = rng.uniform(0.25, 1.0);
    Eigen::Vector3d p = floor_points[i];
    p.x() += rng.uniform(-1.5, 1.5);
    p.y() += rng.uniform(-1.5, 1.5);
    p.z() -= depth;
    // Peak on-axis field 2 k m / d^3 at d = depth + 0.1 m.
    const double d = depth + 0.1;
    const double b = rng.uniform(lo_uT, hi_uT) * 1e-6;
    const double m = b * d * d * d / (2.0 * kMu0Over4Pi);
    Eigen::Vector3d dir(rng.normal(), rng.normal(), rng.normal());
    dir.normalize();
    anomalies.push_back({p, m * dir});
  }
}

Eigen::Vector3d MagneticWorld::ambient_uT(const Eigen::Vector3d& p) const {
  Eigen::Vector3d b = earth_enu_uT;
  for (const auto& a : anomalies) {
    const Eigen::Vector3d r = p - a.pos_m;
    if (r.squaredNorm() < 25.0) b += dipole_field_uT(a.moment_Am2, r);
  }
  return b;
}

}  // namespace magstride::sim
