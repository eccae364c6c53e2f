// The simulator's true magnetic world: Earth field, indoor anomalies from
// ferrous structure (dipoles under the floor along the route), and the boot
// magnet as a finite cylinder (a dense sum of dipoles over its volume; the
// estimator assumes a point dipole).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "tools/sim/random.h"

namespace magstride::sim {

// Field of a point dipole of moment m_Am2 at offset r_m (from dipole to the
// point), in microtesla.
Eigen::Vector3d dipole_field_uT(const Eigen::Vector3d& m_Am2, const Eigen::Vector3d& r_m);

struct CylinderMagnet {
  double diameter_m = 0.020, height_m = 0.010;
  double remanence_T = 1.32;  // NdFeB N42
  int radial_rings = 4, angular_cells = 12, axial_layers = 6;

  // Builds the dipole cloud (magnet frame, axis +z).
  void build();
  double moment_Am2() const;
  // Field at r_m (magnet frame, from the magnet's centre), microtesla, magnet frame.
  Eigen::Vector3d field_uT(const Eigen::Vector3d& r_m) const;
  size_t dipole_count() const { return points_.size(); }

 private:
  std::vector<Eigen::Vector3d> points_;
  std::vector<double> moments_;  // along +z
};

struct Anomaly {
  Eigen::Vector3d pos_m, moment_Am2;
};

struct MagneticWorld {
  Eigen::Vector3d earth_enu_uT = Eigen::Vector3d::Zero();
  std::vector<Anomaly> anomalies;
  // Earth field from total intensity, inclination (down +) and declination.
  void set_earth(double total_uT, double inclination_deg, double declination_deg);
  // Places anomalies every `spacing_m` along the given floor points, each with a
  // peak field between lo and hi uT at 0.1 m above the floor.
  void add_anomalies(const std::vector<Eigen::Vector3d>& floor_points, double spacing_m,
                     double lo_uT, double hi_uT, Rng& rng);
  Eigen::Vector3d ambient_uT(const Eigen::Vector3d& p_m) const;
};

}  // namespace magstride::sim
