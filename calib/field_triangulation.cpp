#include "calib/field_triangulation.h"

#include <numeric>

#include <Eigen/LU>

#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>
#include <CGAL/property_map.h>
#include <CGAL/spatial_sort.h>
#include <CGAL/Spatial_sort_traits_adapter_3.h>

namespace magstride::calib {

namespace {
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_3<unsigned, K>;
using Tds = CGAL::Triangulation_data_structure_3<Vb>;
using Delaunay = CGAL::Delaunay_triangulation_3<K, Tds>;
using Point = K::Point_3;
}  // namespace

struct FieldTriangulation::Impl {
  Delaunay dt;
  std::vector<Eigen::Vector3d> values;
  bool scale_r3 = true;
  Delaunay::Cell_handle hint;

  Result locate_and_interpolate(const Eigen::Vector3d& q, const Fallback& fallback) {
    const Point p(q.x(), q.y(), q.z());
    Delaunay::Locate_type lt;
    int li, lj;
    const Delaunay::Cell_handle c = dt.locate(p, lt, li, lj, hint);
    hint = c;
    Result r;
    if (lt == Delaunay::OUTSIDE_CONVEX_HULL || lt == Delaunay::OUTSIDE_AFFINE_HULL || dt.is_infinite(c)) {
      r.value = fallback(q);
      return r;
    }
    // Barycentric coordinates: solve [v1-v0 v2-v0 v3-v0] l = q - v0.
    Eigen::Vector3d v[4];
    for (int i = 0; i < 4; ++i) {
      const Point& x = c->vertex(i)->point();
      v[i] = Eigen::Vector3d(x.x(), x.y(), x.z());
    }
    Eigen::Matrix3d M;
    M << v[1] - v[0], v[2] - v[0], v[3] - v[0];
    const Eigen::Vector3d l = M.inverse() * (q - v[0]);
    const double w[4] = {1.0 - l.sum(), l(0), l(1), l(2)};
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    for (int i = 0; i < 4; ++i) s += w[i] * values[c->vertex(i)->info()];
    if (scale_r3) s /= q.squaredNorm() * q.norm();
    r.value = s;
    r.inside = true;
    return r;
  }
};

FieldTriangulation::FieldTriangulation() : impl_(std::make_unique<Impl>()) {}
FieldTriangulation::~FieldTriangulation() = default;

bool FieldTriangulation::build(const std::vector<Eigen::Vector3d>& points,
                               const std::vector<Eigen::Vector3d>& values, bool scale_r3,
                               std::string& error) {
  impl_ = std::make_unique<Impl>();
  if (points.size() != values.size()) {
    error = "points and values differ in count";
    return false;
  }
  if (points.size() < 4) {
    error = "a triangulation needs at least 4 points, got " + std::to_string(points.size());
    return false;
  }
  std::vector<std::pair<Point, unsigned>> pts;
  pts.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i)
    pts.emplace_back(Point(points[i].x(), points[i].y(), points[i].z()), static_cast<unsigned>(i));
  impl_->dt.insert(pts.begin(), pts.end());  // spatially sorted inside
  if (impl_->dt.number_of_vertices() != points.size()) {
    error = std::to_string(points.size() - impl_->dt.number_of_vertices()) +
            " duplicate point(s): every bench position must be distinct";
    impl_ = std::make_unique<Impl>();
    return false;
  }
  if (impl_->dt.dimension() < 3) {
    error = "the points span only " + std::to_string(impl_->dt.dimension()) +
            " dimension(s) (all coplanar or collinear): no tetrahedra to interpolate in";
    impl_ = std::make_unique<Impl>();
    return false;
  }
  impl_->scale_r3 = scale_r3;
  impl_->values.resize(values.size());
  for (size_t i = 0; i < values.size(); ++i) {
    const double r = points[i].norm();
    impl_->values[i] = scale_r3 ? values[i] * (r * r * r) : values[i];
  }
  impl_->hint = Delaunay::Cell_handle();
  return true;
}

FieldTriangulation::Result FieldTriangulation::interpolate(const Eigen::Vector3d& q, const Fallback& fallback) {
  return impl_->locate_and_interpolate(q, fallback);
}

std::vector<FieldTriangulation::Result> FieldTriangulation::interpolate_batch(
    const std::vector<Eigen::Vector3d>& q, const Fallback& fallback) {
  std::vector<std::pair<Point, size_t>> order;
  order.reserve(q.size());
  for (size_t i = 0; i < q.size(); ++i) order.emplace_back(Point(q[i].x(), q[i].y(), q[i].z()), i);
  using Map = CGAL::First_of_pair_property_map<std::pair<Point, size_t>>;
  CGAL::spatial_sort(order.begin(), order.end(), CGAL::Spatial_sort_traits_adapter_3<K, Map>());
  std::vector<Result> out(q.size());
  for (const auto& o : order) out[o.second] = impl_->locate_and_interpolate(q[o.second], fallback);
  return out;
}

size_t FieldTriangulation::vertices() const { return impl_->dt.number_of_vertices(); }
size_t FieldTriangulation::cells() const { return impl_->dt.number_of_finite_cells(); }

}  // namespace magstride::calib
