// The document's tabulated field: a CGAL Delaunay triangulation of the bench
// points, and at a query the barycentric interpolation of the vertex values
// over the tetrahedron that contains it. Point location starts from the
// previous query's cell (a walk of a few cells when queries follow a foot's
// path); batches are Hilbert-sorted first so that random queries get the
// same short walks. Outside the convex hull there is no tetrahedron: the
// caller's fallback model answers and the result says so.
//
// Values are interpolated as |p|^3 B (`scale_r3`, the default): the dipole
// falls as 1/r^3, and linear interpolation of the raw field across a cell
// that spans a range of radii is biased by that curvature.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace magstride::calib {

class FieldTriangulation {
 public:
  FieldTriangulation();
  ~FieldTriangulation();
  FieldTriangulation(const FieldTriangulation&) = delete;
  FieldTriangulation& operator=(const FieldTriangulation&) = delete;

  // Fails (false, `error`) for fewer than 4 points, duplicates, or points
  // that span less than 3 dimensions (all coplanar or collinear).
  bool build(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector3d>& values,
             bool scale_r3, std::string& error);

  struct Result {
    Eigen::Vector3d value = Eigen::Vector3d::Zero();
    bool inside = false;  // false: outside the hull, value is the fallback's
  };
  using Fallback = std::function<Eigen::Vector3d(const Eigen::Vector3d&)>;

  // One query; starts from (and updates) the remembered cell.
  Result interpolate(const Eigen::Vector3d& q, const Fallback& fallback);
  // Many queries, in any order; results in the order given.
  std::vector<Result> interpolate_batch(const std::vector<Eigen::Vector3d>& q, const Fallback& fallback);

  size_t vertices() const;
  size_t cells() const;  // finite tetrahedra

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace magstride::calib
