#pragma once
/// Constraint stores. Rows refer to particle rows (not ids); the world remaps them
/// when particles are removed, and drops a constraint that loses any of its particles.
#include <cstdint>
#include <vector>

#include "verletpp/id_map.h"

namespace verletpp {

/// Solve order of a constraint type whose rows may run in parallel: rows grouped by colour
/// so that no two rows of a colour share a particle. The order is a function of the data
/// alone, so any thread count gives the same bits.
struct ColouredOrder {
  std::vector<std::int32_t> order;
  std::vector<std::int32_t> colour_begin;  // colour c is order[colour_begin[c] .. colour_begin[c+1])
  bool dirty = true;
};

/// Time constant (s) of the tension average: one frame at 60 Hz.
inline constexpr float kTensionTimeConstant = 1.0f / 60.0f;

/// XPBD distance constraints |x_a - x_b| = rest_length.
struct DistanceConstraints {
  std::vector<std::int32_t> a, b;
  std::vector<float> rest_length;
  /// Inverse stiffness in m/N (0 = rigid), XPBD style: independent of substeps and iterations.
  std::vector<float> compliance;
  /// |length - rest| / rest above which the constraint breaks; 0 = never.
  std::vector<float> break_strain;
  /// Tension (N) above which the constraint breaks; 0 = never. A rigid link's strain is the
  /// solver's residual, not its load; its tension is the load (see `tension`).
  std::vector<float> break_force;
  /// Tension (N, > 0 pulling, < 0 pushing): each substep's XPBD multiplier summed over its
  /// iterations, over h^2, averaged over time with kTensionTimeConstant. It is the force the
  /// constraint transmits (a hanging chain's top link: the weight below it).
  std::vector<float> tension;
  /// Damping rate (1/s) of the relative speed along the constraint: a damped spring.
  std::vector<float> damping;
  /// 1 = a rope or tether: it resists stretching only and is slack when shorter than rest.
  /// 2 = a long-range attachment: a tether from a rope's anchor to a particle further down,
  /// with the rope's length to there as rest (Kim et al. 2012): heavy loads cannot stretch
  /// the rope however few iterations run. Solved like 1; not a visible link.
  std::vector<std::uint8_t> tether;
  /// For a long-range attachment: the ids [path_first, path_last] of the links between its
  /// anchor and its particle. When any of them is removed (cut, broken, a particle gone)
  /// the attachment goes too, so it never holds a rope that is no longer connected.
  /// -1 for every other row.
  std::vector<std::int64_t> path_first, path_last;
  IdMap ids;
  ColouredOrder solve_order;

  /// The rows in solve order, packed with what a pass reads and the XPBD multiplier it
  /// accumulates, rebuilt with the colouring: a pass streams through it instead of
  /// gathering six arrays through the order.
  struct Packed {
    std::int32_t a, b;
    float rest_length, compliance;
    std::uint32_t tether;
    float lambda;
  };
  std::vector<Packed> packed;

  std::size_t size() const { return a.size(); }
};

/// XPBD angle constraints at the vertex b between the arms b->a and b->c.
/// 2D: the signed angle from arm a to arm c, counter-clockwise positive, in (-pi, pi].
/// 3D: the unsigned angle in [0, pi] (bending; pi = straight).
/// The angle is kept inside [min_angle, max_angle]: equal limits hold one angle (a stiff
/// or bendable joint), a range is a joint limit that is free inside it. In 2D the range
/// is counter-clockwise from min to max and may wrap through pi.
struct AngleConstraints {
  std::vector<std::int32_t> a, b, c;
  std::vector<float> min_angle, max_angle;
  /// Inverse angular stiffness in rad/(N m); 0 = rigid.
  std::vector<float> compliance;
  std::vector<float> lambda;
  IdMap ids;
  ColouredOrder solve_order;

  std::size_t size() const { return a.size(); }
};

/// Shape matching (Mueller et al. 2005, "Meshless deformations based on shape matching"):
/// each group pulls its members toward their rest shape moved by the best-fit rigid motion
/// of the current positions. With stiffness 1 a group is a rigid body made of spheres; it
/// rotates through contacts alone, without angular state per particle.
template <int D> struct ShapeGroups {
  /// Group g owns members[member_begin[g] .. member_begin[g + 1]) (particle rows).
  std::vector<std::int32_t> member_begin{0};
  std::vector<std::int32_t> members;
  /// Per member: rest position minus the group's rest centre of mass (D floats).
  std::vector<float> rest_offset;
  /// Per group: fraction of the way to the goal shape per substep, in [0, 1].
  std::vector<float> stiffness;
  /// Per group: the last best-fit rotation, which warm-starts the next fit and tells the
  /// user the body's pose. 2D: the angle (1 float). 3D: a unit quaternion (x, y, z, w).
  std::vector<float> rotation;
  /// Per group: the current centre of mass (D floats), refreshed by every fit.
  std::vector<float> center;
  IdMap ids;

  static constexpr int rotation_width = D == 2 ? 1 : 4;
  std::size_t size() const { return stiffness.size(); }
};

/// XPBD area (2D) or volume (3D) constraints: a closed boundary, a ring of edges (2 rows per
/// face) or a triangle mesh (3 rows per face), oriented counter-clockwise / outward, keeps
/// its enclosed measure at pressure * rest_volume. Soft blobs keep their body this way.
struct VolumeConstraints {
  /// Constraint k owns members[member_begin[k] .. member_begin[k + 1]) (particle rows, each
  /// once) and faces[face_begin[k] .. face_begin[k + 1]) (indices into its members, D per face).
  std::vector<std::int32_t> member_begin{0};
  std::vector<std::int32_t> members;
  std::vector<std::int32_t> face_begin{0};
  std::vector<std::int32_t> faces;
  std::vector<float> rest_volume;
  /// Target / rest: above 1 the body inflates.
  std::vector<float> pressure;
  /// Inverse stiffness in 1/(N m) (2D) or 1/N m^-2 (3D); 0 = incompressible.
  std::vector<float> compliance;
  std::vector<float> lambda;
  IdMap ids;
  /// Gradient scratch, D floats per member of the constraint being solved.
  std::vector<float> gradient;

  std::size_t size() const { return rest_volume.size(); }
};

/// XPBD pins: particle row held at a world-space target (mouse drag, hanging anchors).
template <int D> struct Pins {
  std::vector<std::int32_t> particle;
  std::vector<float> target;  // D per pin
  std::vector<float> compliance;
  std::vector<float> lambda;
  IdMap ids;

  std::size_t size() const { return particle.size(); }
};

/// Every constraint of a world, solved together in stage 3.
template <int D> struct Constraints {
  DistanceConstraints distance;
  AngleConstraints angles;
  ShapeGroups<D> shapes;
  VolumeConstraints volumes;
  Pins<D> pins;

  std::size_t size() const {
    return distance.size() + angles.size() + shapes.size() + volumes.size() + pins.size();
  }
};

}  // namespace verletpp
