#pragma once
/// Surface properties of particles and colliders.

namespace verletpp {

struct Material {
  /// Coulomb coefficient; a contact's friction is the geometric mean of its two sides'.
  float friction = 0.0f;
  /// Fraction of the approaching normal speed returned; a contact uses the larger side's.
  float restitution = 0.0f;
};

/// Mixed properties of one pair of materials, precomputed per pair.
struct ContactMaterial {
  float friction = 0.0f;
  float restitution = 0.0f;
};

}  // namespace verletpp
