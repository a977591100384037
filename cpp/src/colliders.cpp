// Collider validation and bounds, the one place that says what a valid collider is.
#include <Eigen/LU>

#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

/// Nodes a sampled field may have: 2^28 (1 GiB of distances).
constexpr std::int64_t kMaxFieldNodes = std::int64_t{1} << 28;

template <int D> void require_finite_vector(const Vec<D>& v, const char* name) {
  for (int k = 0; k < D; ++k) require_coordinate(v[k], name);
}

template <int D> void require_field(const SampledField<D>* field) {
  require(field != nullptr, "a sampled collider needs its field");
  std::int64_t nodes = 1;
  for (int k = 0; k < D; ++k) {
    require(field->dims[k] >= 2 && field->dims[k] <= kMaxFieldNodes,
            "values must have at least 2 nodes along every axis, got " + std::to_string(field->dims[k]));
    nodes *= field->dims[k];
    require(nodes <= kMaxFieldNodes, "values must have at most " + std::to_string(kMaxFieldNodes) + " nodes");
  }
  require_finite_vector<D>(field->origin, "origin");
  require_positive(field->cell_size, "cell_size");
  require_finite_vector<D>(field->upper_corner(), "origin + cell_size * (shape - 1)");
  require(field->band > 0.0f, "band must be > 0, got " + number(field->band));
  require(field->smoothing >= 0 && field->smoothing <= 16, "smoothing must be in [0, 16] passes");
  require(static_cast<std::int64_t>(field->values.size()) == nodes, "values must have one entry per node");
  for (std::size_t i = 0; i < field->values.size(); ++i) require_coordinate(field->values[i], element("values", i));
  require(field->solid.empty() || static_cast<std::int64_t>(field->solid.size()) == nodes,
          "the occupancy mask must have one entry per node");
  for (std::uint8_t s : field->solid) require(s <= 1, "the occupancy mask must hold 0 or 1");
}

/// The shape's bounds in its own frame.
template <int D> void update_bounds(Collider<D>& c) {
  const float inf = std::numeric_limits<float>::infinity();
  switch (c.type) {
    case ShapeType::Box:
      c.shape_min = c.center - c.half_extents;
      c.shape_max = c.center + c.half_extents;
      return;
    case ShapeType::OrientedBox: {
      const Vec<D> reach = c.rotation.cwiseAbs() * c.half_extents;
      c.shape_min = c.center - reach;
      c.shape_max = c.center + reach;
      return;
    }
    case ShapeType::Sphere:
      c.shape_min = c.center.array() - c.radius;
      c.shape_max = c.center.array() + c.radius;
      return;
    case ShapeType::Capsule:
      c.shape_min = c.center.cwiseMin(c.axis_end).array() - c.radius;
      c.shape_max = c.center.cwiseMax(c.axis_end).array() + c.radius;
      return;
    case ShapeType::HalfPlane:
      c.shape_min.setConstant(-inf);
      c.shape_max.setConstant(inf);
      return;
    case ShapeType::Sampled: {
      // Outside the grid the field grows from its border values: solid reaching the border
      // extends past it by at most the deepest value.
      const float deepest = *std::min_element(c.field->values.begin(), c.field->values.end());
      const float beyond = std::max(0.0f, -deepest);
      c.shape_min = c.field->origin.array() - beyond;
      c.shape_max = c.field->upper_corner().array() + beyond;
      return;
    }
    case ShapeType::Union:
    case ShapeType::SmoothUnion: {
      // The smooth minimum lies at most blend / 4 below the plain one.
      const float grow = c.type == ShapeType::SmoothUnion ? 0.25f * c.composite->blend : 0.0f;
      c.shape_min = c.composite->first.shape_min.cwiseMin(c.composite->second.shape_min).array() - grow;
      c.shape_max = c.composite->first.shape_max.cwiseMax(c.composite->second.shape_max).array() + grow;
      return;
    }
    case ShapeType::Intersection:  // empty bounds (min > max) touch nothing
      c.shape_min = c.composite->first.shape_min.cwiseMax(c.composite->second.shape_min);
      c.shape_max = c.composite->first.shape_max.cwiseMin(c.composite->second.shape_max);
      return;
    case ShapeType::Subtraction:
      c.shape_min = c.composite->first.shape_min;
      c.shape_max = c.composite->first.shape_max;
      return;
  }
}

}  // namespace

template <int D>
float composite_sample(ShapeType type, const Composite<D>& parts, const Vec<D>& p, Vec<D>* normal) {
  Vec<D> na, nb;
  const float a = shape_sample<D>(parts.first, p, normal ? &na : nullptr);
  if (type == ShapeType::Union || type == ShapeType::Subtraction) {
    const float gap = bounds_gap<D>(parts.second, p);  // b >= gap
    if (type == ShapeType::Union ? gap >= a : -gap <= a) {
      if (normal) *normal = na;
      return a;
    }
  }
  const float b = shape_sample<D>(parts.second, p, normal ? &nb : nullptr);
  switch (type) {
    case ShapeType::Union:
      if (normal) *normal = a <= b ? na : nb;
      return std::min(a, b);
    case ShapeType::Intersection:
      if (normal) *normal = a >= b ? na : nb;
      return std::max(a, b);
    case ShapeType::Subtraction:
      if (normal) *normal = a >= -b ? na : Vec<D>(-nb);
      return std::max(a, -b);
    default: {
      const float h = smooth_weight(a, b, parts.blend);
      if (normal) *normal = direction_or_fallback<D>(Vec<D>(h * na + (1.0f - h) * nb));
      return b + h * (a - b) - parts.blend * h * (1.0f - h);
    }
  }
}


template <int D> void validate_collider(Collider<D>& c, int depth) {
  require(static_cast<int>(c.type) <= static_cast<int>(kLastShapeType), "unknown collider type");
  switch (c.type) {
    case ShapeType::OrientedBox:
      require_rotation<D>(c.rotation, "rotation");
      [[fallthrough]];
    case ShapeType::Box:
      require_finite_vector<D>(c.center, "center");
      for (int k = 0; k < D; ++k) require_positive(c.half_extents[k], "half_extents");
      require_finite_vector<D>(c.half_extents, "half_extents");
      break;
    case ShapeType::Capsule:
      require_finite_vector<D>(c.axis_end, "end");
      [[fallthrough]];
    case ShapeType::Sphere:
      require_finite_vector<D>(c.center, c.type == ShapeType::Capsule ? "start" : "center");
      require_positive(c.radius, "radius");
      require_coordinate(c.radius, "radius");
      break;
    case ShapeType::HalfPlane: {
      require_finite_vector<D>(c.center, "point");
      require_finite_vector<D>(c.normal, "normal");
      const float length = c.normal.norm();
      require(length > 0.0f, "normal must be a non-zero vector");
      c.normal /= length;
      break;
    }
    case ShapeType::Sampled:
      require_field<D>(c.field.get());
      break;
    case ShapeType::Union:
    case ShapeType::Intersection:
    case ShapeType::Subtraction:
    case ShapeType::SmoothUnion: {
      require(c.composite != nullptr, "a composite collider needs its operands");
      require(depth < kMaxCompositeDepth,
              "operands nest deeper than " + std::to_string(kMaxCompositeDepth) + " levels");
      if (c.type == ShapeType::SmoothUnion) {
        require_positive(c.composite->blend, "blend");
        require_coordinate(c.composite->blend, "blend");
      }
      auto parts = std::make_shared<Composite<D>>(*c.composite);
      validate_collider<D>(parts->first, depth + 1);
      validate_collider<D>(parts->second, depth + 1);
      c.composite = std::move(parts);
      break;
    }
  }
  update_bounds<D>(c);
  c.bounds_min = c.shape_min, c.bounds_max = c.shape_max;  // where it is added, until it moves
  c.placed = false;
}

template <int D> std::int64_t World<D>::add_collider(const Collider<D>& input) {
  Collider<D> c = input;
  validate_collider<D>(c);
  require(c.material < materials_.size(), "material must name an existing material, got " + std::to_string(c.material));
  ColliderMotion<D> motion;
  if (c.shape_min.allFinite() && c.shape_max.allFinite()) motion.pivot = 0.5f * (c.shape_min + c.shape_max);
  else if (c.type == ShapeType::HalfPlane) motion.pivot = c.center;
  motion.position = motion.pivot;
  colliders_.push_back(c);
  collider_motion_.push_back(motion);
  collider_frames_.resize(colliders_.size());
  collider_grid_.stale = true;
  wake_all();  // an edit may move what sleeps
  return static_cast<std::int64_t>(colliders_.size() - 1);
}

template <int D>
void World<D>::edit_sampled_collider(std::int64_t index, const std::array<std::int64_t, D>& lo,
                                     const std::array<std::int64_t, D>& shape, const std::uint8_t* solid) {
  if (index < 0 || index >= static_cast<std::int64_t>(colliders_.size()))
    throw std::out_of_range("index: no collider " + std::to_string(index));
  Collider<D>& c = colliders_[static_cast<std::size_t>(index)];
  require(c.type == ShapeType::Sampled && !c.field->solid.empty(),
          "index: collider " + std::to_string(index) + " is not a sampled collider built from a mask");
  std::array<std::int64_t, D> hi{};
  std::int64_t count = 1;
  for (int k = 0; k < D; ++k) {
    require(lo[k] >= 0 && shape[k] >= 0 && lo[k] + shape[k] <= c.field->dims[k],
            "lo + shape must lie inside the collider's grid of nodes");
    hi[k] = lo[k] + shape[k];
    count *= shape[k];
  }
  for (std::int64_t i = 0; i < count; ++i) require(solid[i] <= 1, element("solid", static_cast<std::size_t>(i)) + " must be 0 or 1");
  if (count == 0) return;
  // In place when no one else holds the field (a copied world shares it until it edits).
  std::shared_ptr<SampledField<D>> field = c.field.use_count() == 1
                                               ? std::const_pointer_cast<SampledField<D>>(c.field)
                                               : std::make_shared<SampledField<D>>(*c.field);
  std::array<std::int64_t, D> local{};
  for (std::int64_t i = 0; i < count; ++i) {
    std::int64_t rest = i;
    std::array<std::int64_t, D> node{};
    for (int k = D - 1; k >= 0; --k) local[k] = rest % shape[k], rest /= shape[k];
    for (int k = 0; k < D; ++k) node[k] = lo[k] + local[k];
    field->solid[static_cast<std::size_t>(field->index(node))] = solid[i];
  }
  update_signed_distance<D>(*field, lo, hi);
  c.field = std::move(field);
  update_bounds<D>(c);
  place_colliders();
  wake_all();
}

template void World<2>::edit_sampled_collider(std::int64_t, const std::array<std::int64_t, 2>&,
                                              const std::array<std::int64_t, 2>&, const std::uint8_t*);
template void World<3>::edit_sampled_collider(std::int64_t, const std::array<std::int64_t, 3>&,
                                              const std::array<std::int64_t, 3>&, const std::uint8_t*);
template float composite_sample<2>(ShapeType, const Composite<2>&, const Vec<2>&, Vec<2>*);
template float composite_sample<3>(ShapeType, const Composite<3>&, const Vec<3>&, Vec<3>*);
template void validate_collider<2>(Collider<2>&, int);
template void validate_collider<3>(Collider<3>&, int);
template std::int64_t World<2>::add_collider(const Collider<2>&);
template std::int64_t World<3>::add_collider(const Collider<3>&);

}  // namespace verletpp
