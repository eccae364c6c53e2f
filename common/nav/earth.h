// The navigation frame and the Earth model.
//
// Navigation frame: local level, East-North-Up (x east, y north, z up), origin at
// the foot's position when it was aligned. Heading is not observable by ZUPT, so
// at alignment the frame's x axis is set to the horizontal projection of the
// sensor's x axis (see FootNavigator). Gravity points along -z.
#pragma once

#include <cmath>

#include "common/eigen.h"

namespace magstride {

struct EarthModel {
  // Normal gravity on the WGS-84 ellipsoid (Somigliana) with the free-air
  // correction; latitude and height set by the deployment, not by the data.
  static double normal_gravity_mps2(double latitude_rad, double height_m) {
    const double s2 = std::sin(latitude_rad) * std::sin(latitude_rad);
    const double g0 = 9.7803253359 * (1.0 + 0.00193185265241 * s2) /
                      std::sqrt(1.0 - 0.00669437999013 * s2);
    return g0 - 3.086e-6 * height_m;
  }
  static constexpr double kEarthRate_radps = 7.292115e-5;

  // Earth rotation in ENU at a latitude.
  static Eigen::Vector3d earth_rate_n_radps(double latitude_rad) {
    return Eigen::Vector3d(0.0, kEarthRate_radps * std::cos(latitude_rad),
                           kEarthRate_radps * std::sin(latitude_rad));
  }
};

}  // namespace magstride
