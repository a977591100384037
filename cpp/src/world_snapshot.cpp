// Snapshots: the world as bytes and back (World::snapshot, World::restore).
//
// Format (little-endian, as the machine lays it out; version 1):
//   "VPPSNAP" 0 | u32 version | u32 dimension | u8 kind (0 full, 1 state only)
//   | u64 layout fingerprint | [layout fields] | state fields | carried contact impulses
//   | u64 FNV-1a of every byte before it.
// Each field is its raw bytes; an array is a u64 count and its elements. The two field lists
// (layout_fields, state_fields) are the only place that says what a world is made of:
// writing, reading and copying a state into a world of the same layout all walk them.
// Derived data (grid, contact list order, constraint colouring) is not stored: it is a
// function of the rest, which is why a restored world's future is the original's bit for bit.
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "fnv1a.h"
#include "snapshot_checks.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {
using namespace snapshot;
namespace {

constexpr char kMagic[8] = {'V', 'P', 'P', 'S', 'N', 'A', 'P', '\0'};
constexpr std::uint32_t kVersion = 5;  // 2: sampled and composite colliders, collider motion; 3: bullets;
                                       // 4: shape groups own their collision exclusions; 5: the
                                       // sleepers' checksum in four chains (a version 4 one would
                                       // wake every island)
constexpr std::uint8_t kFull = 0, kStateOnly = 1;
constexpr std::size_t kHeader = sizeof kMagic + 4 + 4 + 1 + 8;

template <typename T> struct IsVector : std::false_type {};
template <typename T> struct IsVector<std::vector<T>> : std::true_type {};
template <typename T> struct IsCollider : std::false_type {};
template <int D> struct IsCollider<Collider<D>> : std::true_type {
  static constexpr int dim = D;
};

/// Writes (Reading = false) or reads (true) fields in one order. Reading checks every
/// length against the bytes left before it allocates.
template <bool Reading> class Archive {
 public:
  std::vector<std::uint8_t> bytes;                   // written
  const std::uint8_t *at = nullptr, *end = nullptr;  // being read
  int depth = 0;                                     // of composite colliders

  /// A collider's shared part (a sampled field, a composite's operands): its fields in
  /// place, read into a new object.
  template <typename T, typename Pointer> void shared(Pointer& part) {
    if constexpr (Reading) {
      auto made = std::make_shared<T>();
      (*this)(*made);
      part = std::move(made);
    } else {
      (*this)(const_cast<T&>(*part));  // writing only reads it
    }
  }

  template <typename T> void raw(T* data, std::size_t count) {
    const std::size_t size = count * sizeof(T);
    if (size == 0) return;  // an empty array's data() may be null, which memcpy must not see
    if constexpr (Reading) {
      if (size > static_cast<std::size_t>(end - at)) fail("truncated");
      std::memcpy(data, at, size);
      at += size;
    } else {
      const auto* b = reinterpret_cast<const std::uint8_t*>(data);
      bytes.insert(bytes.end(), b, b + size);
    }
  }

  template <typename T> void operator()(T& value) {
    using U = std::remove_const_t<T>;
    if constexpr (std::is_same_v<U, IdMap>) {
      IdMap::fields(*this, value);
    } else if constexpr (std::is_same_v<U, WorldSettings>) {
      raw(value.gravity.data(), 3);
      (*this)(value.substeps), (*this)(value.iterations), (*this)(value.threads), (*this)(value.parallel_min_items);
      (*this)(value.damping), (*this)(value.cell_size), (*this)(value.restitution_threshold);
      (*this)(value.max_push_speed), (*this)(value.contact_hertz), (*this)(value.contact_damping_ratio);
      (*this)(value.sleep), (*this)(value.sleep_speed), (*this)(value.sleep_time), (*this)(value.broadphase);
      (*this)(value.contact_events), (*this)(value.collider_grid), (*this)(value.continuous);
    } else if constexpr (std::is_same_v<U, Material>) {
      (*this)(value.friction), (*this)(value.restitution);
    } else if constexpr (IsCollider<U>::value) {
      (*this)(value.type), (*this)(value.center), (*this)(value.half_extents), (*this)(value.axis_end);
      (*this)(value.normal), (*this)(value.rotation), (*this)(value.radius), (*this)(value.material);
      constexpr int D = IsCollider<U>::dim;
      if (value.type == ShapeType::Sampled) shared<SampledField<D>>(value.field);
      if (value.type >= ShapeType::Union && value.type <= kLastShapeType) shared<Composite<D>>(value.composite);
    } else if constexpr (std::is_same_v<U, ColliderMotion<2>> || std::is_same_v<U, ColliderMotion<3>>) {
      (*this)(value.pivot), (*this)(value.position), (*this)(value.rotation), (*this)(value.velocity);
      (*this)(value.angular_velocity), (*this)(value.has_target), (*this)(value.target_position);
      (*this)(value.target_rotation);
    } else if constexpr (std::is_same_v<U, SampledField<2>> || std::is_same_v<U, SampledField<3>>) {
      raw(value.dims.data(), value.dims.size());
      (*this)(value.origin), (*this)(value.cell_size), (*this)(value.band), (*this)(value.smoothing);
      (*this)(value.values), (*this)(value.solid);
    } else if constexpr (std::is_same_v<U, Composite<2>> || std::is_same_v<U, Composite<3>>) {
      if (++depth > kMaxCompositeDepth) fail("composite colliders nest too deep");
      (*this)(value.blend), (*this)(value.first), (*this)(value.second);
      --depth;
    } else if constexpr (IsVector<U>::value) {
      std::uint64_t count = value.size();
      (*this)(count);
      using E = typename U::value_type;
      if constexpr (Reading) {
        // Every element takes at least a byte (an arithmetic one, its size).
        const std::size_t least = std::is_arithmetic_v<E> ? sizeof(E) : 1;
        if (count > static_cast<std::uint64_t>(end - at) / least) fail("truncated");
        value.resize(static_cast<std::size_t>(count));
      }
      if constexpr (std::is_arithmetic_v<E> && !std::is_same_v<E, bool>) {
        raw(value.data(), value.size());
      } else {
        for (auto& element : value) (*this)(element);
      }
    } else if constexpr (std::is_same_v<U, bool>) {
      std::uint8_t byte = value ? 1 : 0;
      (*this)(byte);
      if constexpr (Reading) {
        if (byte > 1) fail("a flag is neither 0 nor 1");
        value = byte == 1;
      }
    } else if constexpr (std::is_enum_v<U>) {
      auto underlying = static_cast<std::underlying_type_t<U>>(value);
      (*this)(underlying);
      if constexpr (Reading) value = static_cast<U>(underlying);
    } else if constexpr (std::is_arithmetic_v<U>) {
      raw(&value, 1);
    } else {  // a fixed-size Eigen vector or matrix
      raw(value.data(), static_cast<std::size_t>(value.size()));
    }
  }
};

}  // namespace

template <int D>
template <typename F, typename... Worlds>
void World<D>::layout_fields(F&& f, Worlds&... w) {
  f(w.particles_.radius...), f(w.particles_.inverse_mass...), f(w.particles_.material...);
  f(w.particles_.collision_group...), f(w.particles_.collision_mask...), f(w.particles_.has_exclusions...);
  f(w.particles_.bullet...);
  f(w.particles_.ids...), f(w.max_radius_...);
  Constraints<D>::layout_fields(f, w.constraints_...);
  f(w.user_excluded_...), f(w.colliders_...), f(w.materials_...);
}

template <int D>
template <typename F, typename... Worlds>
void World<D>::state_fields(F&& f, Worlds&... w) {
  f(w.settings_...), f(w.substep_dt_...);
  f(w.particles_.position...), f(w.particles_.displacement...);
  f(w.particles_.slow_time...), f(w.particles_.asleep...);
  Constraints<D>::state_fields(f, w.constraints_...);
  f(w.collider_motion_...);
  f(w.sleepers_...), f(w.sleepers_checksum_...), f(w.island_...);
  f(w.events_.pairs...), f(w.events_.points...), f(w.events_.normals...), f(w.events_.depths...);
  f(w.events_.collider_pairs...), f(w.events_.collider_points...), f(w.events_.collider_normals...);
  f(w.events_.collider_depths...), f(w.events_.began...), f(w.events_.ended...);
  f(w.events_.collider_began...), f(w.events_.collider_ended...);
}

template <int D> std::uint64_t World<D>::layout_fingerprint() const {
  Archive<false> out;
  layout_fields(out, *this);
  std::uint64_t hash = kFnv1aBasis;
  fnv1a(hash, out.bytes.data(), out.bytes.size());
  return hash;
}

template <int D> std::vector<std::uint8_t> World<D>::snapshot(bool state_only) const {
  contacts_.keepable = false;  // the copy's first frame searches, so the original's does too
  contacts_.forget_room();     // and gives room to drift as the copy's does
  Archive<false> out;
  out.raw(kMagic, sizeof kMagic);
  std::uint32_t version = kVersion, dimension = D;
  std::uint8_t kind = state_only ? kStateOnly : kFull;
  std::uint64_t fingerprint = layout_fingerprint();
  out(version), out(dimension), out(kind), out(fingerprint);
  if (!state_only) layout_fields(out, *this);
  state_fields(out, *this);
  // The impulses the next frame's list starts from, by row (the list itself is rebuilt).
  std::vector<std::uint32_t> a, b;
  std::vector<float> normal, tangent;
  for (const PairContact<D>& c : contacts_.pairs) {
    if (c.normal_impulse <= 0.0f) continue;
    a.push_back(contacts_.rows[c.a]);
    b.push_back(contacts_.rows[c.b]);
    normal.push_back(c.normal_impulse);
    for (int k = 0; k < D; ++k) tangent.push_back(c.tangent_impulse[k]);
  }
  out(a), out(b), out(normal), out(tangent);
  std::uint64_t checksum = kFnv1aBasis;
  fnv1a(checksum, out.bytes.data(), out.bytes.size());
  out(checksum);
  return std::move(out.bytes);
}

template <int D> void World<D>::check_snapshot_layout() const {
  const Particles<D>& p = particles_;
  const std::size_t n = p.radius.size();
  require_size(p.inverse_mass, n, "inverse_mass"), require_size(p.material, n, "material");
  require_size(p.collision_group, n, "collision_group"), require_size(p.collision_mask, n, "collision_mask");
  require_size(p.has_exclusions, n, "has_exclusions"), require_size(p.bullet, n, "bullet");
  require_ids(p.ids, n, "particles");
  for (std::uint32_t m : p.material)
    if (m >= materials_.size()) fail("a particle's material is out of range");
  require_all(p.radius, [](float r) { return std::isfinite(r) && r > 0.0f; }, "radius");
  require_all(p.inverse_mass, finite_at_least_0, "inverse_mass");
  for (const Material& material : materials_)
    if (!finite_at_least_0(material.friction) || !(material.restitution >= 0.0f && material.restitution <= 1.0f))
      fail("a material is out of range");
  constraints_.check_snapshot_layout(n);
  for (const Collider<D>& collider : colliders_) {
    if (collider.material >= materials_.size()) fail("a collider's material is out of range");
    Collider<D> checked = collider;  // the checks add_collider makes, and the bounds they give
    try {
      validate_collider<D>(checked);
    } catch (const std::invalid_argument& error) {
      fail(std::string("a collider is malformed: ") + error.what());
    }
    if (checked.normal != collider.normal) fail("a half-plane's normal is not a unit vector");
  }
  if (!std::isfinite(max_radius_) || max_radius_ < 0.0f) fail("max_radius is out of range");
  if (materials_.empty()) fail("material 0 is missing");
}

template <int D> void World<D>::check_snapshot_state(const World& state) const {
  state.settings_.validate();
  if (state.settings_.broadphase != Broadphase::Grid && state.settings_.broadphase != Broadphase::BruteForce)
    fail("unknown broadphase");
  const std::size_t n = particles_.radius.size();
  require_size(state.particles_.position, n * D, "position"), require_size(state.particles_.displacement, n * D, "displacement");
  require_size(state.particles_.slow_time, n, "slow_time"), require_size(state.particles_.asleep, n, "asleep");
  constraints_.check_snapshot_state(state.constraints_);
  if (!state.island_.empty()) require_size(state.island_, n, "island"), require_rows(state.island_, n, "an island");
  require_all(state.particles_.position, finite, "position"), require_all(state.particles_.displacement, finite, "displacement");
  require_all(state.particles_.slow_time, finite_at_least_0, "slow_time");
  if (!(std::isfinite(state.substep_dt_) && state.substep_dt_ > 0.0f)) fail("the substep length is out of range");
  require_size(state.collider_motion_, colliders_.size(), "collider motion");
  for (const ColliderMotion<D>& m : state.collider_motion_) {
    const bool finite = m.pivot.allFinite() && m.position.allFinite() && m.velocity.allFinite() &&
                        m.angular_velocity.allFinite() && m.target_position.allFinite();
    if (!finite || !is_rotation<D>(m.rotation) || !is_rotation<D>(m.target_rotation)) fail("a collider's motion is malformed");
  }
  std::size_t asleep = 0;
  for (std::uint8_t a : state.particles_.asleep) asleep += a != 0;
  if (asleep != state.sleepers_) fail("the sleeping count does not match the sleep flags");
}

template <int D> void World<D>::restore(const std::uint8_t* bytes, std::size_t size) {
  if (size < kHeader + 8 || std::memcmp(bytes, kMagic, sizeof kMagic) != 0) fail("not a verletpp snapshot");
  std::uint64_t checksum = kFnv1aBasis, stored = 0;
  fnv1a(checksum, bytes, size - 8);
  std::memcpy(&stored, bytes + size - 8, 8);
  if (checksum != stored) fail("corrupted or truncated (checksum mismatch)");
  Archive<true> in;
  in.at = bytes + sizeof kMagic;
  in.end = bytes + size - 8;
  std::uint32_t version = 0, dimension = 0;
  std::uint8_t kind = 0;
  std::uint64_t fingerprint = 0;
  in(version), in(dimension), in(kind);
  if (version != kVersion) fail("version " + std::to_string(version) + ", this verletpp reads version " + std::to_string(kVersion));
  if (dimension != D) fail("of a " + std::to_string(dimension) + "D world, this world is " + std::to_string(D) + "D");
  if (kind != kFull && kind != kStateOnly) fail("unknown kind " + std::to_string(kind));
  in(fingerprint);
  World loaded(settings_);
  if (kind == kFull) layout_fields(in, loaded);
  state_fields(in, loaded);
  std::vector<std::uint32_t> a, b;
  std::vector<float> normal, tangent;
  in(a), in(b), in(normal), in(tangent);
  if (in.at != in.end) fail("has bytes after its end");

  const bool same_layout = fingerprint == layout_fingerprint();
  if (kind == kStateOnly && !same_layout)
    fail("holds state only, for a world of another layout (restore a full snapshot, or into the world it came from)");
  if (kind == kFull) {
    loaded.check_snapshot_layout();
    if (loaded.layout_fingerprint() != fingerprint) fail("its layout does not match its fingerprint");
  }
  const World& layout = same_layout ? *this : loaded;
  layout.check_snapshot_state(loaded);
  const std::size_t n = layout.particles_.radius.size();
  require_size(b, a.size(), "impulse rows"), require_size(normal, a.size(), "normal impulses");
  require_size(tangent, a.size() * D, "tangent impulses");
  require_rows(a, n, "a contact impulse"), require_rows(b, n, "a contact impulse");
  require_all(normal, finite_at_least_0, "normal impulses"), require_all(tangent, finite, "tangent impulses");
  for (std::size_t k = 0; k < a.size(); ++k)
    if (a[k] >= b[k]) fail("a contact impulse's rows are not lower first");

  // Checked: from here on nothing throws.
  const int threads = settings_.threads, parallel_min_items = settings_.parallel_min_items;
  if (same_layout) {
    // Copying into arrays of the same size keeps their memory (and the numpy views on it).
    state_fields([](auto& mine, const auto& theirs) { mine = theirs; }, *this, loaded);
  } else {
    *this = std::move(loaded);
    for (Collider<D>& c : colliders_) validate_collider<D>(c);  // checked above: derives the bounds
    rebuild_contact_materials();
    rebuild_excluded();
    // The multipliers are per-substep scratch (zeroed before use), sized with their tables.
    constraints_.angles.lambda.assign(constraints_.angles.size(), 0.0f);
    constraints_.volumes.lambda.assign(constraints_.volumes.size(), 0.0f);
    constraints_.pins.lambda.assign(constraints_.pins.size(), 0.0f);
  }
  settings_.threads = threads;
  settings_.parallel_min_items = parallel_min_items;
  place_colliders();
  std::vector<PairContact<D>> carried(a.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    PairContact<D>& c = carried[k];
    c.a = a[k];
    c.b = b[k];
    c.normal_impulse = normal[k];
    for (int i = 0; i < D; ++i) c.tangent_impulse[i] = tangent[k * D + i];
  }
  contacts_.carry(n, std::move(carried));
  stats_ = FrameStats{};
  broken_.clear();
}

/// A header field at `offset`, after checking that the bytes start like a snapshot.
template <typename T> T header_field(const std::uint8_t* bytes, std::size_t size, std::size_t offset) {
  if (size < kHeader || std::memcmp(bytes, kMagic, sizeof kMagic) != 0) fail("not a verletpp snapshot");
  T value;
  std::memcpy(&value, bytes + offset, sizeof value);
  return value;
}

std::uint64_t snapshot_layout_fingerprint(const std::uint8_t* bytes, std::size_t size) {
  return header_field<std::uint64_t>(bytes, size, kHeader - 8);
}

std::uint32_t snapshot_dimension(const std::uint8_t* bytes, std::size_t size) {
  return header_field<std::uint32_t>(bytes, size, sizeof kMagic + 4);
}

#define VERLETPP_INSTANTIATE(D)                                                               \
  template std::uint64_t World<D>::layout_fingerprint() const;                                \
  template std::vector<std::uint8_t> World<D>::snapshot(bool) const;                          \
  template void World<D>::restore(const std::uint8_t*, std::size_t);                          \
  template void World<D>::check_snapshot_layout() const;                                      \
  template void World<D>::check_snapshot_state(const World<D>&) const;
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
