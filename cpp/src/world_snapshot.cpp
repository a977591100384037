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
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

constexpr char kMagic[8] = {'V', 'P', 'P', 'S', 'N', 'A', 'P', '\0'};
constexpr std::uint32_t kVersion = 4;  // 2: sampled and composite colliders, collider motion; 3: bullets;
                                       // 4: shape groups own their collision exclusions
constexpr std::uint8_t kFull = 0, kStateOnly = 1;
constexpr std::size_t kHeader = sizeof kMagic + 4 + 4 + 1 + 8;

template <typename T> struct IsVector : std::false_type {};
template <typename T> struct IsVector<std::vector<T>> : std::true_type {};
template <typename T> struct IsCollider : std::false_type {};
template <int D> struct IsCollider<Collider<D>> : std::true_type {
  static constexpr int dim = D;
};

[[noreturn]] void fail(const std::string& why) { throw std::invalid_argument("snapshot: " + why); }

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

template <typename T> void require_size(const std::vector<T>& v, std::size_t n, const char* what) {
  if (v.size() != n)
    fail(std::string(what) + " has " + std::to_string(v.size()) + " entries, expected " + std::to_string(n));
}

template <typename T> void require_rows(const std::vector<T>& rows, std::size_t n, const char* what) {
  for (T r : rows)
    if (r < 0 || static_cast<std::uint64_t>(r) >= n) fail(std::string(what) + " refers to a row out of range");
}

/// A CSR offset array over `total` entries: starts at 0, never decreases, ends at total.
void require_offsets(const std::vector<std::int32_t>& begin, std::size_t total, const char* what) {
  if (begin.empty() || begin.front() != 0 || static_cast<std::size_t>(begin.back()) != total) fail(std::string(what) + " is malformed");
  for (std::size_t k = 1; k < begin.size(); ++k)
    if (begin[k] < begin[k - 1]) fail(std::string(what) + " is malformed");
}

/// Every value passes `ok` (finite, in range): the solver assumes what add_* checks.
template <typename T, typename Ok> void require_all(const std::vector<T>& values, Ok ok, const char* what) {
  for (const T& v : values)
    if (!ok(v)) fail(std::string(what) + " holds a value out of range");
}
bool finite(float v) { return std::isfinite(v); }
bool finite_at_least_0(float v) { return std::isfinite(v) && v >= 0.0f; }

void require_ids(const IdMap& ids, std::size_t n, const char* what) {
  if (ids.size() != n || !ids.consistent()) fail(std::string("the ids of ") + what + " are inconsistent");
}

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
  const DistanceConstraints& d = constraints_.distance;
  const std::size_t m = d.a.size();
  require_size(d.b, m, "distance b"), require_size(d.rest_length, m, "rest_length");
  require_size(d.compliance, m, "compliance"), require_size(d.break_strain, m, "break_strain");
  require_size(d.break_force, m, "break_force"), require_size(d.damping, m, "damping");
  require_size(d.tether, m, "tether"), require_size(d.path_first, m, "path_first");
  require_size(d.path_last, m, "path_last");
  require_rows(d.a, n, "a distance constraint"), require_rows(d.b, n, "a distance constraint");
  require_ids(d.ids, m, "distance constraints");
  for (std::uint8_t t : d.tether)
    if (t > 2) fail("a distance constraint's tether is out of range");
  for (const auto* values : {&d.rest_length, &d.compliance, &d.break_strain, &d.break_force, &d.damping})
    require_all(*values, finite_at_least_0, "a distance constraint");
  const AngleConstraints& an = constraints_.angles;
  const std::size_t k = an.a.size();
  require_size(an.b, k, "angle b"), require_size(an.c, k, "angle c"), require_size(an.min_angle, k, "min_angle");
  require_size(an.max_angle, k, "max_angle"), require_size(an.compliance, k, "angle compliance");
  require_rows(an.a, n, "an angle constraint"), require_rows(an.b, n, "an angle constraint");
  require_rows(an.c, n, "an angle constraint");
  require_ids(an.ids, k, "angle constraints");
  require_all(an.min_angle, finite, "min_angle"), require_all(an.max_angle, finite, "max_angle");
  require_all(an.compliance, finite_at_least_0, "angle compliance");
  const ShapeGroups<D>& s = constraints_.shapes;
  const std::size_t g = s.stiffness.size();
  require_size(s.member_begin, g + 1, "member_begin");
  require_offsets(s.member_begin, s.members.size(), "member_begin");
  require_rows(s.members, n, "a shape group");
  require_size(s.rest_offset, s.members.size() * D, "rest_offset");
  require_ids(s.ids, g, "shape groups");
  require_size(s.exclusion_begin, g + 1, "exclusion_begin");
  require_offsets(s.exclusion_begin, s.exclusions.size(), "exclusion_begin");
  require_all(s.rest_offset, finite, "rest_offset");
  require_all(s.stiffness, [](float k) { return k >= 0.0f && k <= 1.0f; }, "stiffness");
  const VolumeConstraints& v = constraints_.volumes;
  const std::size_t c = v.rest_volume.size();
  require_size(v.pressure, c, "pressure"), require_size(v.compliance, c, "volume compliance");
  require_size(v.member_begin, c + 1, "member_begin"), require_size(v.face_begin, c + 1, "face_begin");
  require_offsets(v.member_begin, v.members.size(), "member_begin");
  if (v.faces.size() % D != 0) fail("volume faces are malformed");
  require_offsets(v.face_begin, v.faces.size() / D, "face_begin");  // counts faces, D entries each
  require_rows(v.members, n, "a volume constraint");
  for (std::size_t q = 0; q < c; ++q)
    for (std::int32_t f = D * v.face_begin[q]; f < D * v.face_begin[q + 1]; ++f)
      if (v.faces[f] < 0 || v.faces[f] >= v.member_begin[q + 1] - v.member_begin[q]) fail("a volume face is out of range");
  require_ids(v.ids, c, "volume constraints");
  for (const auto* values : {&v.rest_volume, &v.pressure, &v.compliance}) require_all(*values, finite_at_least_0, "a volume constraint");
  const Pins<D>& pins = constraints_.pins;
  require_size(pins.compliance, pins.particle.size(), "pin compliance");
  require_rows(pins.particle, n, "a pin");
  require_ids(pins.ids, pins.particle.size(), "pins");
  require_all(pins.compliance, finite_at_least_0, "pin compliance");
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
  require_size(state.constraints_.distance.tension, constraints_.distance.a.size(), "tension");
  const std::size_t groups = constraints_.shapes.stiffness.size();
  require_size(state.constraints_.shapes.rotation, groups * ShapeGroups<D>::rotation_width, "rotation");
  require_size(state.constraints_.shapes.center, groups * D, "center");
  require_size(state.constraints_.pins.target, constraints_.pins.particle.size() * D, "pin target");
  if (!state.island_.empty()) require_size(state.island_, n, "island"), require_rows(state.island_, n, "an island");
  require_all(state.particles_.position, finite, "position"), require_all(state.particles_.displacement, finite, "displacement");
  require_all(state.particles_.slow_time, finite_at_least_0, "slow_time");
  require_all(state.constraints_.shapes.rotation, finite, "rotation"), require_all(state.constraints_.pins.target, finite, "pin target");
  require_all(state.constraints_.distance.tension, finite, "tension");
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
