// Collider validation and bounds.
#include <Eigen/LU>

#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {

template <int D> void update_bounds(Collider<D>& c) {
  const float inf = std::numeric_limits<float>::infinity();
  switch (c.type) {
    case ShapeType::Box:
      c.bounds_min = c.center - c.half_extents;
      c.bounds_max = c.center + c.half_extents;
      return;
    case ShapeType::OrientedBox: {
      const Vec<D> reach = c.rotation.cwiseAbs() * c.half_extents;
      c.bounds_min = c.center - reach;
      c.bounds_max = c.center + reach;
      return;
    }
    case ShapeType::Sphere:
      c.bounds_min = c.center.array() - c.radius;
      c.bounds_max = c.center.array() + c.radius;
      return;
    case ShapeType::Capsule:
      c.bounds_min = c.center.cwiseMin(c.axis_end).array() - c.radius;
      c.bounds_max = c.center.cwiseMax(c.axis_end).array() + c.radius;
      return;
    case ShapeType::HalfPlane:
      c.bounds_min.setConstant(-inf);
      c.bounds_max.setConstant(inf);
      return;
  }
}

namespace {

template <int D> void require_finite_vector(const Vec<D>& v, const char* name) {
  for (int k = 0; k < D; ++k) require_coordinate(v[k], name);
}

}  // namespace

template <int D> std::int64_t World<D>::add_collider(const Collider<D>& input) {
  Collider<D> c = input;
  require_finite_vector<D>(c.center, "center");
  require(c.material < materials_.size(), "material must name an existing material, got " + std::to_string(c.material));
  switch (c.type) {
    case ShapeType::OrientedBox: {
      for (int i = 0; i < D; ++i)
        for (int j = 0; j < D; ++j) require_finite(c.rotation(i, j), "rotation");
      const float error = (c.rotation.transpose() * c.rotation - Mat<D>::Identity()).cwiseAbs().maxCoeff();
      require(error < 1e-4f && c.rotation.determinant() > 0.0f, "rotation must be a proper rotation matrix");
    }
      [[fallthrough]];
    case ShapeType::Box:
      for (int k = 0; k < D; ++k) require_positive(c.half_extents[k], "half_extents");
      require_finite_vector<D>(c.half_extents, "half_extents");
      break;
    case ShapeType::Capsule:
      require_finite_vector<D>(c.axis_end, "end");
      [[fallthrough]];
    case ShapeType::Sphere:
      require_positive(c.radius, "radius");
      require_coordinate(c.radius, "radius");
      break;
    case ShapeType::HalfPlane: {
      require_finite_vector<D>(c.normal, "normal");
      const float length = c.normal.norm();
      require(length > 0.0f, "normal must be a non-zero vector");
      c.normal /= length;
      break;
    }
  }
  update_bounds<D>(c);
  colliders_.push_back(c);
  wake_all();  // an edit may move what sleeps
  return static_cast<std::int64_t>(colliders_.size() - 1);
}

template void update_bounds<2>(Collider<2>&);
template void update_bounds<3>(Collider<3>&);
template std::int64_t World<2>::add_collider(const Collider<2>&);
template std::int64_t World<3>::add_collider(const Collider<3>&);

}  // namespace verletpp
