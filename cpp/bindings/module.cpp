// verletpp._core: the pybind11 layer. Arrays arrive already shaped and typed by the
// Python package (python/verletpp/world.py); values are validated again by the engine,
// which throws std::invalid_argument (ValueError) or std::out_of_range (IndexError)
// before changing anything.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <optional>
#include <atomic>
#include <string_view>

#include "verletpp/batch.h"
#include "verletpp/world.h"

namespace py = pybind11;
using namespace verletpp;

namespace {

template <typename T> using Array = py::array_t<T, py::array::c_style | py::array::forcecast>;

template <typename T> std::size_t rows_of(const Array<T>& a) { return a.ndim() == 0 ? 1 : static_cast<std::size_t>(a.shape(0)); }

template <typename T> void require_length(const Array<T>& a, std::size_t n, const char* name) {
  if (static_cast<std::size_t>(a.size()) != n)
    throw std::invalid_argument(std::string(name) + " must have " + std::to_string(n) + " entries, got " + std::to_string(a.size()));
}

/// The world as Python holds it: the engine plus what keeps Python from breaking it.
///  - `views`: numpy views of its particle arrays that are alive. While any is, adding or
///    removing particles raises BufferError (as a bytearray with exported buffers does):
///    growth would leave the views on freed memory, removal would shift their rows.
///  - `stepping`: set while step() runs with the GIL released; every other call (from another
///    Python thread) raises RuntimeError instead of racing the engine. Both are read and
///    written only with the GIL held, so no call can slip between a check and a step.
template <int D> struct PyWorld : World<D> {
  using World<D>::World;
  std::int64_t views = 0;
  std::atomic<bool> stepping{false};
};

template <int D> void require_idle(const PyWorld<D>& w) {
  if (w.stepping.load()) throw std::runtime_error("the world is stepping in another thread: wait for step() to return");
}

template <int D> void require_no_views(const PyWorld<D>& w, const char* action) {
  if (w.views > 0)
    throw py::buffer_error("cannot " + std::string(action) + " while " + std::to_string(w.views) +
                           " numpy view(s) of the world's particle arrays (positions, radii, ...) are alive: "
                           "del them, or keep copies (np.array(world.positions))");
}

/// What a view's base holds: its world (kept alive) and the world's count of live views.
template <int D> struct ViewLease {
  PyObject* owner;
  PyWorld<D>* world;
};

/// An (N, width) view of engine memory. Its base is a lease that keeps the world alive and
/// counted in `views` until the last array derived from it is gone.
template <int D, typename T>
py::array view(std::vector<T>& data, std::size_t rows, std::size_t width, py::object owner, bool writeable) {
  std::vector<py::ssize_t> shape{static_cast<py::ssize_t>(rows)}, strides{static_cast<py::ssize_t>(width * sizeof(T))};
  if (width > 1) {
    shape.push_back(static_cast<py::ssize_t>(width));
    strides.push_back(sizeof(T));
  }
  PyWorld<D>& w = owner.cast<PyWorld<D>&>();
  require_idle(w);
  py::capsule lease(new ViewLease<D>{owner.inc_ref().ptr(), &w}, [](void* p) {
    auto* l = static_cast<ViewLease<D>*>(p);
    --l->world->views;
    Py_DECREF(l->owner);
    delete l;
  });
  ++w.views;
  static T empty{};
  py::array a(py::dtype::of<T>(), shape, strides, data.empty() ? &empty : data.data(), lease);
  if (!writeable) a.attr("flags").attr("writeable") = false;
  return a;
}

/// The binding of a read-only view of one per-particle array (`width` values a particle).
template <int D, typename T> auto particle_view(std::vector<T> Particles<D>::*array, std::size_t width) {
  return [array, width](py::object self) {
    PyWorld<D>& w = self.cast<PyWorld<D>&>();
    return view<D>(w.particles().*array, w.particles().size(), width, self, false);
  };
}

// A setting's value from Python and back: gravity is a list of D (the rest of the 3 zero),
// the broadphase its name, everything else the field's own type.
template <typename T> T setting_from(py::handle value) { return value.cast<T>(); }
template <> std::array<float, 3> setting_from(py::handle value) {
  const auto g = value.cast<std::vector<float>>();
  std::array<float, 3> out{0.0f, 0.0f, 0.0f};
  for (std::size_t k = 0; k < g.size() && k < 3; ++k) out[k] = g[k];
  return out;
}
template <> Broadphase setting_from(py::handle value) {
  const std::string b = value.cast<std::string>();
  if (b == "grid") return Broadphase::Grid;
  if (b == "brute_force") return Broadphase::BruteForce;
  throw std::invalid_argument("broadphase must be 'grid' or 'brute_force', got '" + b + "'");
}
template <int D, typename T> py::object setting_to(const T& value) { return py::cast(value); }
template <int D> py::object setting_to(const std::array<float, 3>& g) {
  return py::cast(std::vector<float>(g.begin(), g.begin() + D));
}
template <int D> py::object setting_to(const Broadphase& b) {
  return py::str(b == Broadphase::Grid ? "grid" : "brute_force");
}

/// Settings from a dict of some of them (the rest default), checked.
WorldSettings settings_from(py::dict d) {
  WorldSettings s;
  for_each_setting([&](const char* name, auto field) {
    if (d.contains(name)) s.*field = setting_from<std::decay_t<decltype(s.*field)>>(d[name]);
  });
  s.validate();
  return s;
}

template <int D> py::dict settings_dict(const WorldSettings& s) {
  py::dict d;
  for_each_setting([&](const char* name, auto field) { d[name] = setting_to<D>(s.*field); });
  return d;
}

py::dict stats_dict(const FrameStats& s) {
  py::dict d, t;
  d["particles"] = s.particles;
  d["constraints"] = s.constraints;
  d["colliders"] = s.colliders;
  d["contacts"] = s.contacts;
  d["collider_contacts"] = s.collider_contacts;
  d["contacts_all_substeps"] = s.contacts_all_substeps;
  d["grid_cells"] = s.grid_cells;
  d["list_builds"] = s.list_builds;
  d["patched_pairs"] = s.patched_pairs;
  d["list_pairs"] = s.list_pairs;
  d["broken_constraints"] = s.broken_constraints;
  d["substeps"] = s.substeps;
  d["threads"] = s.threads;
  t["integrate"] = s.time.integrate_ms;
  t["broadphase"] = s.time.broadphase_ms;
  t["collide_particles"] = s.time.collide_particles_ms;
  t["solve_constraints"] = s.time.solve_constraints_ms;
  t["collide_colliders"] = s.time.collide_colliders_ms;
  t["total"] = s.time.total_ms;
  d["time_ms"] = t;
  return d;
}

/// A copy of a vector as a numpy array of `rows` x `width`.
template <typename T> Array<T> copy_of(const std::vector<T>& v, std::size_t width = 1) {
  const std::size_t rows = width ? v.size() / width : 0;
  Array<T> out = width > 1 ? Array<T>({static_cast<py::ssize_t>(rows), static_cast<py::ssize_t>(width)})
                           : Array<T>(static_cast<py::ssize_t>(rows));
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

/// Particle rows mapped to their ids.
template <int D> Array<std::int64_t> ids_of_rows(const World<D>& w, const std::vector<std::int32_t>& rows) {
  Array<std::int64_t> out(static_cast<py::ssize_t>(rows.size()));
  for (std::size_t k = 0; k < rows.size(); ++k) out.mutable_data()[k] = w.particles().ids.id_of(rows[k]);
  return out;
}

Array<std::int64_t> ids_of(const IdMap& ids) {
  Array<std::int64_t> out(static_cast<py::ssize_t>(ids.size()));
  std::copy(ids.ids().begin(), ids.ids().end(), out.mutable_data());
  return out;
}

/// Range sizes from a begin array (one entry per range plus one).
Array<std::int64_t> sizes_of(const std::vector<std::int32_t>& begin) {
  Array<std::int64_t> out(static_cast<py::ssize_t>(begin.size() - 1));
  for (std::size_t k = 0; k + 1 < begin.size(); ++k) out.mutable_data()[k] = begin[k + 1] - begin[k];
  return out;
}

template <int D> py::dict events_dict(const ContactEvents<D>& e) {
  py::dict d;
  d["pairs"] = copy_of(e.pairs, 2), d["points"] = copy_of(e.points, D), d["normals"] = copy_of(e.normals, D);
  d["depths"] = copy_of(e.depths);
  d["collider_pairs"] = copy_of(e.collider_pairs, 2), d["collider_points"] = copy_of(e.collider_points, D);
  d["collider_normals"] = copy_of(e.collider_normals, D), d["collider_depths"] = copy_of(e.collider_depths);
  d["began"] = copy_of(e.began, 2), d["ended"] = copy_of(e.ended, 2);
  d["collider_began"] = copy_of(e.collider_began, 2), d["collider_ended"] = copy_of(e.collider_ended, 2);
  return d;
}

template <int D> Vec<D> vec(const Array<float>& a, const char* name) {
  if (a.size() != D) throw std::invalid_argument(std::string(name) + " must have " + std::to_string(D) + " components, got " + std::to_string(a.size()));
  Vec<D> v;
  for (int k = 0; k < D; ++k) v[k] = a.data()[k];
  return v;
}

const char* const kShapeNames[] = {"box", "oriented_box", "sphere", "capsule", "half_plane", "sampled",
                                   "union", "intersection", "subtraction", "smooth_union"};

/// A sampled field's values (or mask) as a numpy array of the field's shape.
template <int D, typename T> py::array_t<T> field_array(const SampledField<D>& f, const std::vector<T>& data) {
  std::vector<py::ssize_t> shape(f.dims.begin(), f.dims.end());
  py::array_t<T> out(shape);
  std::copy(data.begin(), data.end(), out.mutable_data());
  return out;
}

template <int D> py::dict collider_dict(const Collider<D>& c, bool with_material = true) {
  auto list = [](const Vec<D>& v) { return std::vector<float>(v.data(), v.data() + D); };
  py::dict d;
  d["type"] = kShapeNames[static_cast<int>(c.type)];
  switch (c.type) {
    case ShapeType::Box:
      d["center"] = list(c.center), d["half_extents"] = list(c.half_extents);
      break;
    case ShapeType::OrientedBox: {
      d["center"] = list(c.center), d["half_extents"] = list(c.half_extents);
      std::vector<std::vector<float>> r(D, std::vector<float>(D));
      for (int i = 0; i < D; ++i)
        for (int j = 0; j < D; ++j) r[i][j] = c.rotation(i, j);
      d["rotation"] = r;
      break;
    }
    case ShapeType::Sphere:
      d["center"] = list(c.center), d["radius"] = c.radius;
      break;
    case ShapeType::Capsule:
      d["start"] = list(c.center), d["end"] = list(c.axis_end), d["radius"] = c.radius;
      break;
    case ShapeType::HalfPlane:
      d["point"] = list(c.center), d["normal"] = list(c.normal);
      break;
    case ShapeType::Sampled:
      d["origin"] = list(c.field->origin), d["cell_size"] = c.field->cell_size;
      d["values"] = field_array<D>(*c.field, c.field->values);
      if (std::isfinite(c.field->band)) d["band"] = c.field->band;
      if (!c.field->solid.empty()) d["smoothing"] = c.field->smoothing;
      if (!c.field->solid.empty()) d["solid"] = field_array<D>(*c.field, c.field->solid).attr("astype")("bool");
      break;
    default: {
      // Left-folded operands come back as one flat list: union(a, b, c) stays three operands.
      py::list operands;
      const Collider<D>* at = &c;
      std::vector<const Collider<D>*> rest;
      while (at->type == c.type && at->composite && (c.type != ShapeType::SmoothUnion || at->composite->blend == c.composite->blend)) {
        rest.push_back(&at->composite->second);
        at = &at->composite->first;
      }
      operands.append(collider_dict<D>(*at, false));
      for (auto k = rest.rbegin(); k != rest.rend(); ++k) operands.append(collider_dict<D>(**k, false));
      d["operands"] = operands;
      if (c.type == ShapeType::SmoothUnion) d["blend"] = c.composite->blend;
      break;
    }
  }
  if (with_material) d["material"] = c.material;
  return d;
}

/// Rows of an (N, D) array of points, checked for its shape.
template <int D> std::size_t points_of(const Array<float>& a, const char* name) {
  if (a.ndim() != 2 || a.shape(1) != D)
    throw std::invalid_argument(std::string(name) + " must be an (N, " + std::to_string(D) + ") array");
  return static_cast<std::size_t>(a.shape(0));
}

/// The array the engine writes into: the caller's `out`, which must be exactly dtype T,
/// C-contiguous, writeable, of `shape` (a converted copy would take the values and leave the
/// caller's array as it was), or a new one.
template <typename T> py::array output_array(const std::optional<py::array>& given, std::vector<py::ssize_t> shape) {
  if (!given) return Array<T>(shape);
  const py::array& out = *given;
  std::string expected = "(";
  for (std::size_t k = 0; k < shape.size(); ++k) expected += std::to_string(shape[k]) + (k + 1 < shape.size() ? ", " : "");
  expected += shape.size() == 1 ? ",)" : ")";
  bool ok = out.dtype().is(py::dtype::of<T>()) && (out.flags() & py::array::c_style) && out.writeable() &&
            out.ndim() == static_cast<py::ssize_t>(shape.size());
  for (std::size_t k = 0; ok && k < shape.size(); ++k) ok = out.shape(k) == shape[k];
  if (!ok)
    throw std::invalid_argument("out must be a writeable C-contiguous " + std::string(py::str(py::dtype::of<T>())) +
                                " array of shape " + expected);
  return out;
}

/// Rows of matching (N, D) origins and directions.
template <int D> std::size_t rays_of(const Array<float>& origins, const Array<float>& directions) {
  const std::size_t n = points_of<D>(origins, "origins");
  if (points_of<D>(directions, "directions") != n) throw std::invalid_argument("origins and directions must have as many rows");
  return n;
}

/// Ray hits as a dict of arrays, one row per hit (see World.raycast).
template <int D> py::dict ray_hits_dict(const std::vector<RayHit<D>>& hits) {
  const auto rows = static_cast<py::ssize_t>(hits.size());
  Array<std::int64_t> particle(rows), collider(rows);
  Array<float> distance(rows), point({rows, py::ssize_t{D}}), normal({rows, py::ssize_t{D}});
  for (std::size_t q = 0; q < hits.size(); ++q) {
    particle.mutable_data()[q] = hits[q].particle, collider.mutable_data()[q] = hits[q].collider;
    distance.mutable_data()[q] = hits[q].distance;
    row<D>(point.mutable_data(), q) = hits[q].point, row<D>(normal.mutable_data(), q) = hits[q].normal;
  }
  py::dict out;
  out["particle"] = particle, out["collider"] = collider, out["distance"] = distance;
  out["point"] = point, out["normal"] = normal;
  return out;
}

py::tuple hits_tuple(const QueryHits& hits) {
  Array<std::int64_t> offsets(static_cast<py::ssize_t>(hits.offsets.size())), ids(static_cast<py::ssize_t>(hits.ids.size()));
  std::copy(hits.offsets.begin(), hits.offsets.end(), offsets.mutable_data());
  std::copy(hits.ids.begin(), hits.ids.end(), ids.mutable_data());
  return py::make_tuple(offsets, ids);
}

template <int D> Mat<D> matrix(const Array<float>& a, const char* name) {
  if (a.size() != D * D) throw std::invalid_argument(std::string(name) + " must be a " + std::to_string(D) + "x" + std::to_string(D) + " matrix");
  Mat<D> m;
  for (int i = 0; i < D; ++i)
    for (int j = 0; j < D; ++j) m(i, j) = a.data()[i * D + j];
  return m;
}

/// A field's grid with no values yet, its node count checked (the engine checks the rest).
template <int D>
SampledField<D> empty_field(const Array<float>& origin, float cell_size, const std::array<std::int64_t, D>& shape, float band) {
  SampledField<D> field;
  field.dims = shape, field.origin = vec<D>(origin, "origin"), field.cell_size = cell_size, field.band = band;
  std::int64_t nodes = 1;
  for (std::int64_t k : shape) {
    if (k < 2 || k > (std::int64_t{1} << 28)) throw std::invalid_argument("shape must have at least 2 nodes per axis");
    nodes *= k;
    if (nodes > (std::int64_t{1} << 28)) throw std::invalid_argument("shape has too many nodes");
  }
  return field;
}

template <int D> Vec<D> vec_of(const py::dict& d, const char* key) {
  if (!d.contains(key)) throw std::invalid_argument(std::string(key) + " is missing");
  return vec<D>(Array<float>(d[key]), key);
}

template <int D> SampledField<D> field_of(const py::dict& d) {
  SampledField<D> f;
  if (!d.contains("values")) throw std::invalid_argument("values is missing");
  Array<float> values(d["values"]);
  if (values.ndim() != D) throw std::invalid_argument("values must be a " + std::to_string(D) + "-dimensional array, got " + std::to_string(values.ndim()) + " dimensions");
  for (int k = 0; k < D; ++k) f.dims[k] = values.shape(k);
  f.values.assign(values.data(), values.data() + values.size());
  f.origin = vec_of<D>(d, "origin");
  if (!d.contains("cell_size")) throw std::invalid_argument("cell_size is missing");
  f.cell_size = d["cell_size"].cast<float>();
  if (d.contains("band") && !d["band"].is_none()) f.band = d["band"].cast<float>();
  if (d.contains("smoothing")) f.smoothing = d["smoothing"].cast<std::int32_t>();
  if (d.contains("solid") && !d["solid"].is_none()) {
    const py::object bytes = py::module_::import("numpy").attr("asarray")(d["solid"]).attr("astype")("uint8");
    Array<std::uint8_t> solid(bytes);
    if (solid.ndim() != D || !std::equal(f.dims.begin(), f.dims.end(), solid.shape(), [](std::int64_t a, py::ssize_t b) { return a == b; }))
      throw std::invalid_argument("solid must have the shape of values");
    f.solid.assign(solid.data(), solid.data() + solid.size());
  }
  return f;
}

/// A collider from its dict (the scene format's fields); the engine validates it.
template <int D> Collider<D> collider_of(const py::handle& spec, int depth = 0) {
  if (!py::isinstance<py::dict>(spec)) throw std::invalid_argument("a collider must be a dict with a 'type'");
  const py::dict d = py::reinterpret_borrow<py::dict>(spec);
  if (!d.contains("type")) throw std::invalid_argument("type is missing");
  const std::string type = py::str(d["type"]);
  const auto* name = std::find(std::begin(kShapeNames), std::end(kShapeNames), type);
  if (name == std::end(kShapeNames)) throw std::invalid_argument("type must be a collider type (box, sphere, ...), got '" + type + "'");
  Collider<D> c;
  c.type = static_cast<ShapeType>(name - std::begin(kShapeNames));
  switch (c.type) {
    case ShapeType::OrientedBox:
      if (!d.contains("rotation")) throw std::invalid_argument("rotation is missing");
      c.rotation = matrix<D>(Array<float>(d["rotation"]), "rotation");
      [[fallthrough]];
    case ShapeType::Box:
      c.center = vec_of<D>(d, "center"), c.half_extents = vec_of<D>(d, "half_extents");
      break;
    case ShapeType::Sphere:
      c.center = vec_of<D>(d, "center"), c.radius = d["radius"].cast<float>();
      break;
    case ShapeType::Capsule:
      c.center = vec_of<D>(d, "start"), c.axis_end = vec_of<D>(d, "end"), c.radius = d["radius"].cast<float>();
      break;
    case ShapeType::HalfPlane:
      c.center = vec_of<D>(d, "point"), c.normal = vec_of<D>(d, "normal");
      break;
    case ShapeType::Sampled:
      c.field = std::make_shared<SampledField<D>>(field_of<D>(d));
      break;
    default: {
      if (depth >= kMaxCompositeDepth) throw std::invalid_argument("operands nest deeper than " + std::to_string(kMaxCompositeDepth) + " levels");
      if (!d.contains("operands") || !py::isinstance<py::sequence>(d["operands"]) || py::len(d["operands"]) < 2)
        throw std::invalid_argument("operands must be a list of at least 2 colliders");
      const float blend = c.type == ShapeType::SmoothUnion ? (d.contains("blend") ? d["blend"].cast<float>() : -1.0f) : 0.0f;
      const py::sequence operands = d["operands"];
      // Left fold: (((a op b) op c) ...).
      Collider<D> folded = collider_of<D>(operands[0], depth + 1);
      for (std::size_t k = 1; k < operands.size(); ++k) {
        auto parts = std::make_shared<Composite<D>>();
        parts->first = std::move(folded);
        parts->second = collider_of<D>(operands[k], depth + 1);
        parts->blend = blend;
        folded = Collider<D>();
        folded.type = c.type;
        folded.composite = std::move(parts);
      }
      c = std::move(folded);
      break;
    }
  }
  return c;
}

template <int D> void bind_world(py::module_& m, const char* name) {
  using W = PyWorld<D>;
  // The removals by id: one shape, World's method the only difference.
  auto removal = [](void (World<D>::*remove)(const std::int64_t*, std::size_t)) {
    return [remove](W& w, Array<std::int64_t> ids) { require_idle(w); (w.*remove)(ids.data(), ids.size()); };
  };
  py::class_<W> cls(m, name, "The C++ world; use verletpp.World, which validates and documents every argument.");
  cls.def(py::init([](py::dict settings) { return new W(settings_from(settings)); }), py::arg("settings"))
      .def_property_readonly_static("dim", [](py::object) { return D; })
      .def("settings", [](const W& w) { require_idle(w); return settings_dict<D>(w.settings()); })
      .def("set_settings", [](W& w, py::dict d) { require_idle(w);
        py::dict merged = settings_dict<D>(w.settings());
        for (auto item : d) merged[item.first] = item.second;
        w.set_settings(settings_from(merged));
      }, py::arg("settings"))
      .def("add_material", [](W& w, float friction, float restitution) { require_idle(w);
        return w.add_material(Material{friction, restitution});
      }, py::arg("friction"), py::arg("restitution"))
      .def("set_material", [](W& w, std::size_t index, float friction, float restitution) { require_idle(w);
        w.set_material(index, Material{friction, restitution});
      }, py::arg("index"), py::arg("friction"), py::arg("restitution"))
      .def("materials", [](const W& w) { require_idle(w);
        std::vector<std::pair<float, float>> out;
        for (const Material& mat : w.materials()) out.emplace_back(mat.friction, mat.restitution);
        return out;
      })
      .def("add_particles", [](W& w, Array<float> x, Array<float> r, Array<float> inv_m, Array<std::uint32_t> mat,
                               std::optional<Array<double>> v) {
        require_idle(w);
        require_no_views(w, "add particles");
        const std::size_t n = rows_of(r);
        require_length(x, n * D, "positions");
        require_length(inv_m, n, "inverse_mass");
        require_length(mat, n, "material");
        if (v) require_length(*v, n * D, "velocities");
        return w.add_particles(n, x.data(), r.data(), inv_m.data(), mat.data(), v ? v->data() : nullptr);
      }, py::arg("positions"), py::arg("radii"), py::arg("inverse_mass"), py::arg("material"), py::arg("velocities"))
      .def("remove_particles", [](W& w, Array<std::int64_t> ids) {
        require_idle(w);
        require_no_views(w, "remove particles");
        w.remove_particles(ids.data(), ids.size());
      }, py::arg("ids"))
      .def("rows", [](const W& w, Array<std::int64_t> ids, const char* argument) { require_idle(w);
        Array<std::int64_t> out(ids.size());
        for (py::ssize_t k = 0; k < ids.size(); ++k)
          out.mutable_data()[k] = static_cast<std::int64_t>(w.particle_row(ids.data()[k], argument));
        return out;
      }, py::arg("ids"), py::arg("argument"))
      .def("ids", [](const W& w) { require_idle(w); return ids_of(w.particles().ids); })
      .def("count", [](const W& w) { require_idle(w); return w.particles().size(); })
      .def("positions", [](py::object self) {
        W& w = self.cast<W&>();
        return view<D>(w.particles().position, w.particles().size(), D, self, true);
      })
      .def("previous_positions", [](py::object self) {
        W& w = self.cast<W&>();
        require_idle(w);                  // the refresh reads what a step writes
        w.refresh_previous_positions();
        return view<D>(w.particles().previous_position, w.particles().size(), D, self, false);
      })
      .def("displacements", particle_view<D>(&Particles<D>::displacement, D))
      .def("radii", particle_view<D>(&Particles<D>::radius, 1))
      .def("inverse_masses", particle_view<D>(&Particles<D>::inverse_mass, 1))
      .def("particle_materials", particle_view<D>(&Particles<D>::material, 1))
      .def("collision_groups", particle_view<D>(&Particles<D>::collision_group, 1))
      .def("asleep", particle_view<D>(&Particles<D>::asleep, 1))
      .def("bullets", particle_view<D>(&Particles<D>::bullet, 1))
      .def("slow_times", particle_view<D>(&Particles<D>::slow_time, 1))
      .def("wake_all", [](W& w) { require_idle(w); w.wake_all(); })
      .def("set_sleep_state", [](W& w, Array<std::int64_t> ids, Array<std::uint8_t> asleep, Array<float> slow_time) {
        require_idle(w);
        require_length(asleep, ids.size(), "asleep");
        require_length(slow_time, ids.size(), "slow_time");
        w.set_sleep_state(ids.data(), ids.size(), asleep.data(), slow_time.data());
      }, py::arg("ids"), py::arg("asleep"), py::arg("slow_time"))
      .def("collision_masks", particle_view<D>(&Particles<D>::collision_mask, 1))
      .def("velocities", [](const W& w) { require_idle(w);
        Array<float> out({static_cast<py::ssize_t>(w.particles().size()), static_cast<py::ssize_t>(D)});
        w.get_velocities(out.mutable_data());
        return out;
      })
      .def("set_velocities", [](W& w, Array<std::int64_t> ids, Array<double> v) { require_idle(w);
        require_length(v, ids.size() * D, "velocities");
        w.set_velocities(ids.data(), ids.size(), v.data());
      }, py::arg("ids"), py::arg("velocities"))
      .def("set_collision_filter", [](W& w, Array<std::int64_t> ids, Array<std::uint32_t> group, Array<std::uint32_t> mask) { require_idle(w);
        require_length(group, ids.size(), "group");
        require_length(mask, ids.size(), "mask");
        w.set_collision_filter(ids.data(), ids.size(), group.data(), mask.data());
      }, py::arg("ids"), py::arg("group"), py::arg("mask"))
      .def("set_bullets", [](W& w, Array<std::int64_t> ids, Array<std::uint8_t> bullet) { require_idle(w);
        require_length(bullet, ids.size(), "bullet");
        w.set_bullets(ids.data(), ids.size(), bullet.data());
      }, py::arg("ids"), py::arg("bullet"))
      .def("add_distance_constraints", [](W& w, Array<std::int64_t> a, Array<std::int64_t> b, std::optional<Array<float>> rest,
                                          Array<float> compliance, Array<float> break_strain, Array<float> damping,
                                          Array<std::uint8_t> tether, std::optional<Array<float>> break_force) { require_idle(w);
        const std::size_t n = a.size();
        require_length(b, n, "b");
        if (rest) require_length(*rest, n, "rest_length");
        require_length(compliance, n, "compliance");
        require_length(break_strain, n, "break_strain");
        require_length(damping, n, "damping");
        require_length(tether, n, "rope");
        if (break_force) require_length(*break_force, n, "break_force");
        DistanceConstraintBatch batch{n, a.data(), b.data()};
        batch.rest_lengths = rest ? rest->data() : nullptr;
        batch.compliances = compliance.data();
        batch.break_strains = break_strain.data();
        batch.break_forces = break_force ? break_force->data() : nullptr;
        batch.dampings = damping.data();
        batch.tethers = tether.data();
        return w.add_distance_constraints(batch);
      }, py::arg("a"), py::arg("b"), py::arg("rest"), py::arg("compliance"), py::arg("break_strain"), py::arg("damping"),
         py::arg("tether"), py::arg("break_force") = py::none())
      .def("add_long_range_attachments", [](W& w, Array<std::int64_t> anchors, Array<std::int64_t> particles,
                                            std::optional<Array<float>> rest, std::optional<Array<std::int64_t>> path) {
        require_idle(w);
        const std::size_t n = anchors.size();
        require_length(particles, n, "particles");
        if (rest) require_length(*rest, n, "rest_length");
        // path: (n, 2) link id ranges, -1 for none.
        std::vector<std::int64_t> first, last;
        if (path) {
          require_length(*path, 2 * n, "path");
          for (std::size_t k = 0; k < n; ++k) first.push_back(path->data()[2 * k]), last.push_back(path->data()[2 * k + 1]);
        }
        return w.add_long_range_attachments({n, anchors.data(), particles.data(), rest ? rest->data() : nullptr,
                                             path ? first.data() : nullptr, path ? last.data() : nullptr});
      }, py::arg("anchors"), py::arg("particles"), py::arg("rest"), py::arg("path"))
      .def("long_range_attachments", [](const W& w) { require_idle(w);
        // (ids, anchor ids, particle ids, rest lengths, path (n, 2) link ids) as arrays: a copy.
        const LongRangeAttachments& c = w.long_range_attachments();
        const std::size_t n = c.size();
        Array<std::int64_t> path({static_cast<py::ssize_t>(n), py::ssize_t{2}});
        for (std::size_t k = 0; k < n; ++k) path.mutable_data()[2 * k] = c.path_first[k], path.mutable_data()[2 * k + 1] = c.path_last[k];
        return py::make_tuple(ids_of(c.ids), ids_of_rows(w, c.anchor), ids_of_rows(w, c.particle), copy_of(c.rest_length), path);
      })
      .def("add_pins", [](W& w, Array<std::int64_t> ids, Array<float> targets, Array<float> compliance) { require_idle(w);
        require_length(targets, ids.size() * D, "targets");
        require_length(compliance, ids.size(), "compliance");
        return w.add_pins(ids.size(), ids.data(), targets.data(), compliance.data());
      }, py::arg("ids"), py::arg("targets"), py::arg("compliance"))
      .def("set_pin_targets", [](W& w, Array<std::int64_t> ids, Array<float> targets) { require_idle(w);
        require_length(targets, ids.size() * D, "targets");
        w.set_pin_targets(ids.data(), ids.size(), targets.data());
      }, py::arg("ids"), py::arg("targets"))
      .def("remove_pins", removal(&World<D>::remove_pins), py::arg("ids"))
      .def("remove_distance_constraints", removal(&World<D>::remove_distance_constraints), py::arg("ids"))
      .def("remove_long_range_attachments", removal(&World<D>::remove_long_range_attachments), py::arg("ids"))
      .def("remove_angle_constraints", removal(&World<D>::remove_angle_constraints), py::arg("ids"))
      .def("remove_shape_groups", removal(&World<D>::remove_shape_groups), py::arg("ids"))
      .def("remove_volume_constraints", removal(&World<D>::remove_volume_constraints), py::arg("ids"))
      .def("pins", [](const W& w) { require_idle(w);
        const Pins<D>& p = w.pins();
        const std::size_t n = p.size();
        Array<std::int64_t> id(n), particle(n);
        Array<float> target({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(D)}), compliance(n);
        for (std::size_t k = 0; k < n; ++k) {
          id.mutable_data()[k] = p.ids.id_of(k);
          particle.mutable_data()[k] = w.particles().ids.id_of(p.particle[k]);
          compliance.mutable_data()[k] = p.compliance[k];
          for (int c = 0; c < D; ++c) target.mutable_data()[k * D + c] = p.target[k * D + c];
        }
        return py::make_tuple(id, particle, target, compliance);
      })
      .def("exclude_collisions", [](W& w, Array<std::int64_t> a, Array<std::int64_t> b) { require_idle(w);
        require_length(b, a.size(), "b");
        w.exclude_collisions(a.data(), b.data(), a.size());
      }, py::arg("a"), py::arg("b"))
      .def("include_collisions", [](W& w, Array<std::int64_t> a, Array<std::int64_t> b) { require_idle(w);
        require_length(b, a.size(), "b");
        w.include_collisions(a.data(), b.data(), a.size());
      }, py::arg("a"), py::arg("b"))
      .def("distance_constraints", [](const W& w) { require_idle(w);
        // (ids, a ids, b ids, rest, compliance, break_strain, damping, tether 0/1) as arrays: a copy.
        const DistanceConstraints& c = w.distance_constraints();
        const std::size_t n = c.size();
        Array<std::int64_t> id(n), a(n), b(n);
        Array<float> rest(n), compliance(n), strain(n), damping(n);
        Array<std::uint8_t> tether(n);
        for (std::size_t k = 0; k < n; ++k) {
          id.mutable_data()[k] = c.ids.id_of(k);
          a.mutable_data()[k] = w.particles().ids.id_of(c.a[k]);
          b.mutable_data()[k] = w.particles().ids.id_of(c.b[k]);
          rest.mutable_data()[k] = c.rest_length[k];
          compliance.mutable_data()[k] = c.compliance[k];
          strain.mutable_data()[k] = c.break_strain[k];
          damping.mutable_data()[k] = c.damping[k];
          tether.mutable_data()[k] = c.tether[k];
        }
        return py::make_tuple(id, a, b, rest, compliance, strain, damping, tether);
      })
      .def("constraint_tensions", [](const W& w) { require_idle(w);
        return copy_of(w.distance_constraints().tension);   // N, by row, averaged over ~1/60 s
      })
      .def("distance_break_forces", [](const W& w) { require_idle(w);
        return copy_of(w.distance_constraints().break_force);
      })
      .def("constraint_strains", [](const W& w) { require_idle(w);
        // (length - rest) / rest per distance constraint row (0 for rest 0), without copying the store.
        const DistanceConstraints& c = w.distance_constraints();
        const float* x = w.particles().position.data();
        Array<float> out(static_cast<py::ssize_t>(c.size()));
        for (std::size_t k = 0; k < c.size(); ++k) {
          const float rest = c.rest_length[k];
          const float length = (row<D>(x, c.a[k]) - row<D>(x, c.b[k])).norm();
          out.mutable_data()[k] = rest > 0.0f ? (length - rest) / rest : 0.0f;
        }
        return out;
      })
      .def("add_angle_constraints", [](W& w, Array<std::int64_t> a, Array<std::int64_t> b, Array<std::int64_t> c,
                                       std::optional<Array<float>> min, std::optional<Array<float>> max, Array<float> compliance) { require_idle(w);
        const std::size_t n = a.size();
        require_length(b, n, "b");
        require_length(c, n, "c");
        if (min) require_length(*min, n, "min_angle");
        if (max) require_length(*max, n, "max_angle");
        require_length(compliance, n, "compliance");
        return w.add_angle_constraints({n, a.data(), b.data(), c.data(), min ? min->data() : nullptr,
                                        max ? max->data() : nullptr, compliance.data()});
      }, py::arg("a"), py::arg("b"), py::arg("c"), py::arg("min_angle"), py::arg("max_angle"), py::arg("compliance"))
      .def("angle_constraints", [](const W& w) { require_idle(w);
        const AngleConstraints& c = w.angle_constraints();
        return py::make_tuple(ids_of(c.ids), ids_of_rows(w, c.a), ids_of_rows(w, c.b), ids_of_rows(w, c.c),
                              copy_of(c.min_angle), copy_of(c.max_angle), copy_of(c.compliance));
      })
      .def("add_shape_groups", [](W& w, Array<std::int64_t> sizes, Array<std::int64_t> ids, Array<float> stiffness,
                                  std::optional<Array<float>> rest_offsets, std::optional<Array<float>> rotations,
                                  std::optional<Array<std::uint8_t>> collide_within) { require_idle(w);
        require_length(stiffness, sizes.size(), "stiffness");
        std::int64_t total = 0;
        for (py::ssize_t g = 0; g < sizes.size(); ++g) total += std::max<std::int64_t>(0, sizes.data()[g]);
        require_length(ids, static_cast<std::size_t>(total), "ids");
        if (rest_offsets) require_length(*rest_offsets, static_cast<std::size_t>(total) * D, "rest_offsets");
        if (rotations) require_length(*rotations, sizes.size() * ShapeGroups<D>::rotation_width, "rotations");
        if (collide_within) require_length(*collide_within, sizes.size(), "collide_within");
        return w.add_shape_groups({static_cast<std::size_t>(sizes.size()), sizes.data(), ids.data(), stiffness.data(),
                                   rest_offsets ? rest_offsets->data() : nullptr, rotations ? rotations->data() : nullptr,
                                   collide_within ? collide_within->data() : nullptr});
      }, py::arg("sizes"), py::arg("ids"), py::arg("stiffness"), py::arg("rest_offsets"), py::arg("rotations"),
         py::arg("collide_within"))
      .def("shape_groups", [](const W& w) { require_idle(w);
        // (ids, sizes, member ids, stiffness, rest offsets, centres, rotations, excluded pair counts)
        const ShapeGroups<D>& g = w.shape_groups();
        return py::make_tuple(ids_of(g.ids), sizes_of(g.member_begin), ids_of_rows(w, g.members), copy_of(g.stiffness),
                              copy_of(g.rest_offset, D), copy_of(g.center, D),
                              copy_of(g.rotation, ShapeGroups<D>::rotation_width), sizes_of(g.exclusion_begin));
      })
      .def("add_volume_constraint", [](W& w, Array<std::int64_t> faces, float pressure, float compliance,
                                       std::optional<float> rest_volume) { require_idle(w);
        if (faces.size() % D) throw std::invalid_argument("faces must have " + std::to_string(D) + " particle ids per face");
        return w.add_volume_constraint(faces.size() / D, faces.data(), pressure, compliance,
                                       rest_volume ? &*rest_volume : nullptr);
      }, py::arg("faces"), py::arg("pressure"), py::arg("compliance"), py::arg("rest_volume"))
      .def("excluded_pairs", [](const W& w, bool user_only) { require_idle(w);
        // (K, 2) particle ids that never collide with each other (user_only: the ones
        // exclude_collisions made, not the shape groups').
        const auto& keys = user_only ? w.user_excluded_pairs() : w.excluded_pairs();
        Array<std::int64_t> out({static_cast<py::ssize_t>(keys.size()), py::ssize_t{2}});
        for (std::size_t k = 0; k < keys.size(); ++k) {
          out.mutable_data()[2 * k] = static_cast<std::int64_t>(keys[k] >> 32);
          out.mutable_data()[2 * k + 1] = static_cast<std::int64_t>(keys[k] & 0xffffffffu);
        }
        return out;
      }, py::arg("user_only") = false)
      .def("volume_constraints", [](const W& w) { require_idle(w);
        // (ids, face counts, faces as particle ids (F, D), rest volumes, pressures, compliances)
        const VolumeConstraints& v = w.volume_constraints();
        Array<std::int64_t> faces({static_cast<py::ssize_t>(v.faces.size() / D), static_cast<py::ssize_t>(D)});
        for (std::size_t k = 0; k < v.size(); ++k)
          for (std::int32_t f = v.face_begin[k] * D; f < v.face_begin[k + 1] * D; ++f)
            faces.mutable_data()[f] = w.particles().ids.id_of(v.members[v.member_begin[k] + v.faces[f]]);
        return py::make_tuple(ids_of(v.ids), sizes_of(v.face_begin), faces, copy_of(v.rest_volume),
                              copy_of(v.pressure), copy_of(v.compliance));
      })
      .def("enclosed_volumes", [](const W& w) { require_idle(w); return copy_of(w.enclosed_volumes()); })
      .def("update_contact_events", [](W& w) { require_idle(w); w.update_contact_events(); })
      .def("contact_events", [](const W& w) { require_idle(w); return events_dict<D>(w.contact_events()); })
      .def("distance_constraint_rows", [](const W& w) { require_idle(w);
        const DistanceConstraints& c = w.distance_constraints();
        Array<std::int32_t> out({static_cast<py::ssize_t>(c.size()), py::ssize_t{2}});
        for (std::size_t k = 0; k < c.size(); ++k) out.mutable_data()[2 * k] = c.a[k], out.mutable_data()[2 * k + 1] = c.b[k];
        return out;
      })
      .def("broken_constraints", [](const W& w) { require_idle(w);
        const auto& broken = w.broken_constraints();
        Array<std::int64_t> ids(broken.size());
        Array<float> strain(broken.size());
        for (std::size_t k = 0; k < broken.size(); ++k) ids.mutable_data()[k] = broken[k].id, strain.mutable_data()[k] = broken[k].strain;
        return py::make_tuple(ids, strain);
      })
      .def("add_collider", [](W& w, const py::dict& spec, std::uint32_t material) { require_idle(w);
        Collider<D> c = collider_of<D>(spec);
        c.material = material;
        return w.add_collider(c);
      }, py::arg("spec"), py::arg("material"))
      .def("set_collider_velocity", [](W& w, std::int64_t index, Array<float> velocity, Array<float> angular) { require_idle(w);
        require_length(angular, 3, "angular_velocity");
        w.set_collider_velocity(index, vec<D>(velocity, "velocity"), vec<3>(angular, "angular_velocity"));
      }, py::arg("index"), py::arg("velocity"), py::arg("angular_velocity"))
      .def("move_collider", [](W& w, std::int64_t index, Array<float> position, Array<float> rotation) { require_idle(w);
        w.move_collider(index, vec<D>(position, "position"), matrix<D>(rotation, "rotation"));
      }, py::arg("index"), py::arg("position"), py::arg("rotation"))
      .def("set_collider_pose", [](W& w, std::int64_t index, Array<float> position, Array<float> rotation) { require_idle(w);
        w.set_collider_pose(index, vec<D>(position, "position"), matrix<D>(rotation, "rotation"));
      }, py::arg("index"), py::arg("position"), py::arg("rotation"))
      .def("set_collider_pivot", [](W& w, std::int64_t index, Array<float> pivot) { require_idle(w);
        w.set_collider_pivot(index, vec<D>(pivot, "pivot"));
      }, py::arg("index"), py::arg("pivot"))
      .def("collider_motion", [](const W& w, std::int64_t index) { require_idle(w);
        const auto& motions = w.collider_motions();
        if (index < 0 || index >= static_cast<std::int64_t>(motions.size())) throw std::out_of_range("index: no collider " + std::to_string(index));
        const ColliderMotion<D>& m = motions[index];
        auto list = [](const auto& v) { return std::vector<float>(v.data(), v.data() + v.size()); };
        std::vector<std::vector<float>> r(D, std::vector<float>(D));
        for (int i = 0; i < D; ++i)
          for (int j = 0; j < D; ++j) r[i][j] = m.rotation(i, j);
        py::dict d;
        d["pivot"] = list(m.pivot), d["position"] = list(m.position), d["rotation"] = r;
        d["velocity"] = list(m.velocity), d["angular_velocity"] = list(m.angular_velocity);
        return d;
      }, py::arg("index"))
      .def("edit_sampled_collider", [](W& w, std::int64_t index, Array<std::int64_t> lo, Array<std::uint8_t> solid) { require_idle(w);
        require_length(lo, D, "lo");
        if (solid.ndim() != D) throw std::invalid_argument("solid must be a " + std::to_string(D) + "-dimensional array");
        std::array<std::int64_t, D> low{}, shape{};
        for (int k = 0; k < D; ++k) low[k] = lo.data()[k], shape[k] = solid.shape(k);
        w.edit_sampled_collider(index, low, shape, solid.data());
      }, py::arg("index"), py::arg("lo"), py::arg("solid"))
      .def("colliders", [](const W& w) { require_idle(w);
        py::list out;
        for (const Collider<D>& c : w.colliders()) out.append(collider_dict<D>(c));
        return out;
      })
      .def("collider_distance", [](const W& w, Array<float> points, std::int64_t index) { require_idle(w);
        // Signed distance of each point to collider `index`, or to the union of all (-1).
        const std::size_t n = points.size() / D;
        Array<float> out(n);
        const auto& cs = w.colliders();
        if (index >= static_cast<std::int64_t>(cs.size()) || index < -1) throw std::out_of_range("collider index " + std::to_string(index) + " out of range");
        for (std::size_t i = 0; i < n; ++i) {
          const Vec<D> p = row<D>(points.data(), i);
          float best = std::numeric_limits<float>::infinity();
          for (std::size_t k = 0; k < cs.size(); ++k)
            if (index < 0 || static_cast<std::int64_t>(k) == index) best = std::min(best, distance<D>(cs[k], p));
          out.mutable_data()[i] = best;
        }
        return out;
      }, py::arg("points"), py::arg("index"))
      .def("query_point", [](const W& w, Array<float> points, std::uint32_t group, std::uint32_t mask) { require_idle(w);
        const std::size_t n = points_of<D>(points, "points");
        return hits_tuple(w.query_point(points.data(), n, QueryFilter{group, mask}));
      }, py::arg("points"), py::arg("group"), py::arg("mask"))
      .def("query_radius", [](const W& w, Array<float> centres, float radius, std::uint32_t group, std::uint32_t mask) { require_idle(w);
        const std::size_t n = points_of<D>(centres, "centres");
        return hits_tuple(w.query_radius(centres.data(), n, radius, QueryFilter{group, mask}));
      }, py::arg("centres"), py::arg("radius"), py::arg("group"), py::arg("mask"))
      .def("query_box", [](const W& w, Array<float> lo, Array<float> hi, std::uint32_t group, std::uint32_t mask) { require_idle(w);
        const std::size_t n = points_of<D>(lo, "lo");
        if (points_of<D>(hi, "hi") != n) throw std::invalid_argument("lo and hi must have as many rows");
        return hits_tuple(w.query_box(lo.data(), hi.data(), n, QueryFilter{group, mask}));
      }, py::arg("lo"), py::arg("hi"), py::arg("group"), py::arg("mask"))
      .def("nearest", [](const W& w, Array<float> points, int k, std::uint32_t group, std::uint32_t mask) { require_idle(w);
        const std::size_t n = points_of<D>(points, "points");
        if (k < 1 || k > 4096) throw std::invalid_argument("k must be in [1, 4096], got " + std::to_string(k));
        Array<std::int64_t> ids({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(k)});
        Array<float> distances({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(k)});
        w.nearest(points.data(), n, k, ids.mutable_data(), distances.mutable_data(), QueryFilter{group, mask});
        return py::make_tuple(ids, distances);
      }, py::arg("points"), py::arg("k"), py::arg("group"), py::arg("mask"))
      .def("raycast", [](const W& w, Array<float> origins, Array<float> directions, float max_distance, std::uint32_t group,
                         std::uint32_t mask) { require_idle(w);
        const std::size_t n = rays_of<D>(origins, directions);
        return ray_hits_dict<D>(w.raycast(origins.data(), directions.data(), n, max_distance, QueryFilter{group, mask}));
      }, py::arg("origins"), py::arg("directions"), py::arg("max_distance"), py::arg("group"), py::arg("mask"))
      .def("raycast_all", [](const W& w, Array<float> origins, Array<float> directions, float max_distance,
                             std::uint32_t group, std::uint32_t mask) { require_idle(w);
        const std::size_t n = rays_of<D>(origins, directions);
        const RayHitList<D> list = w.raycast_all(origins.data(), directions.data(), n, max_distance, QueryFilter{group, mask});
        py::dict out = ray_hits_dict<D>(list.hits);
        Array<std::int64_t> offsets(static_cast<py::ssize_t>(list.offsets.size()));
        std::copy(list.offsets.begin(), list.offsets.end(), offsets.mutable_data());
        out["offsets"] = offsets;
        return out;
      }, py::arg("origins"), py::arg("directions"), py::arg("max_distance"), py::arg("group"), py::arg("mask"))
      .def("collider_bounds", [](const W& w, std::int64_t index) { require_idle(w);
        const auto& cs = w.colliders();
        if (index >= static_cast<std::int64_t>(cs.size()) || index < 0) throw std::out_of_range("collider index " + std::to_string(index) + " out of range");
        Array<float> lo(D), hi(D);
        std::copy(cs[index].bounds_min.data(), cs[index].bounds_min.data() + D, lo.mutable_data());
        std::copy(cs[index].bounds_max.data(), cs[index].bounds_max.data() + D, hi.mutable_data());
        return py::make_tuple(lo, hi);
      }, py::arg("index"))
      .def("collider_gradient", [](const W& w, Array<float> points, std::int64_t index) { require_idle(w);
        const std::size_t n = points.size() / D;
        const auto& cs = w.colliders();
        if (index >= static_cast<std::int64_t>(cs.size()) || index < 0) throw std::out_of_range("collider index " + std::to_string(index) + " out of range");
        Array<float> out({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(D)});
        for (std::size_t i = 0; i < n; ++i) row<D>(out.mutable_data(), i) = gradient<D>(cs[index], row<D>(points.data(), i));
        return out;
      }, py::arg("points"), py::arg("index"))
      .def("step", [](W& w, float dt, int frames) {
        require_idle(w);
        w.stepping = true;
        struct Done {
          W& w;
          ~Done() { w.stepping = false; }   // with the GIL held again (released below, inside)
        } done{w};
        py::gil_scoped_release release;
        w.step(dt, frames);
      }, py::arg("dt"), py::arg("frames"))
      .def("take_frames", [](W& w, double real_seconds, double dt, int max_frames) { require_idle(w);
        return w.take_frames(real_seconds, dt, max_frames);
      }, py::arg("real_seconds"), py::arg("dt"), py::arg("max_frames"))
      .def("note_frame_start", [](W& w) { require_idle(w); w.note_frame_start(); })
      .def("frame_fraction", [](const W& w, double dt) { require_idle(w); return w.frame_fraction(dt); }, py::arg("dt"))
      .def("interpolated_positions", [](const W& w, float alpha, std::optional<py::array> out) { require_idle(w);
        py::array into = output_array<float>(out, {static_cast<py::ssize_t>(w.particles().size()), py::ssize_t{D}});
        w.interpolated_positions(alpha, static_cast<float*>(into.mutable_data()));
        return into;
      }, py::arg("alpha"), py::arg("out"))
      .def("interpolated_rotations", [](const W& w, float alpha, std::optional<py::array> out) { require_idle(w);
        const auto groups = static_cast<py::ssize_t>(w.constraints().shapes.size());
        py::array into = D == 2 ? output_array<float>(out, {groups}) : output_array<float>(out, {groups, py::ssize_t{4}});
        w.interpolated_rotations(alpha, static_cast<float*>(into.mutable_data()));
        return into;
      }, py::arg("alpha"), py::arg("out"))
      .def("state_hash", [](const W& w) { require_idle(w); return w.state_hash(); })
      .def("snapshot", [](const W& w, bool state_only) { require_idle(w);
        const std::vector<std::uint8_t> bytes = w.snapshot(state_only);
        return py::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
      }, py::arg("state_only") = false)
      .def("restore", [](W& w, const py::bytes& data) { require_idle(w);
        const std::string_view text = data;
        const auto* bytes = reinterpret_cast<const std::uint8_t*>(text.data());
        // Another layout replaces every array, which live views would still point into (the
        // fingerprint, a pass over the layout, only matters while a view is alive).
        if (w.views > 0 && snapshot_layout_fingerprint(bytes, text.size()) != w.layout_fingerprint())
          require_no_views(w, "restore a snapshot of another layout");
        w.restore(bytes, text.size());
      }, py::arg("data"))
      .def("substep_dt", [](const W& w) { require_idle(w); return w.substep_dt(); })
      .def("find_contacts", [](W& w, const std::string& method) { require_idle(w);
        const auto pairs = w.find_contacts(method == "brute_force" ? Broadphase::BruteForce : Broadphase::Grid);
        Array<std::int64_t> out({static_cast<py::ssize_t>(pairs.size()), py::ssize_t{2}});
        for (std::size_t k = 0; k < pairs.size(); ++k) out.mutable_data()[2 * k] = pairs[k].first, out.mutable_data()[2 * k + 1] = pairs[k].second;
        return out;
      }, py::arg("method"))
      .def("contact_impulses", [](const W& w) { require_idle(w);
        const auto c = w.contact_impulses();
        const py::ssize_t n = static_cast<py::ssize_t>(c.a.size());
        Array<std::int64_t> ids({n, py::ssize_t{2}});
        for (py::ssize_t k = 0; k < n; ++k) ids.mutable_data()[2 * k] = c.a[k], ids.mutable_data()[2 * k + 1] = c.b[k];
        Array<double> normal({n}), tangent({n, py::ssize_t{D}});
        std::copy(c.normal.begin(), c.normal.end(), normal.mutable_data());
        std::copy(c.tangent.begin(), c.tangent.end(), tangent.mutable_data());
        py::dict out;
        out["ids"] = ids, out["normal"] = normal, out["tangent"] = tangent;
        return out;
      })
      .def("set_contact_impulses", [](W& w, Array<std::int64_t> a, Array<std::int64_t> b, Array<double> normal,
                                      Array<double> tangent) { require_idle(w);
        require_length(b, a.size(), "b");
        require_length(normal, a.size(), "normal");
        require_length(tangent, a.size() * D, "tangent");
        w.set_contact_impulses(a.size(), a.data(), b.data(), normal.data(), tangent.data());
      }, py::arg("a"), py::arg("b"), py::arg("normal"), py::arg("tangent"))
      .def("stats", [](const W& w) { require_idle(w); return stats_dict(w.stats()); });

  // Batches (verletpp.Batch): distinct worlds of one particle count, stepped with the GIL
  // released, each on one thread; optional (N, T, P, D) float32 arrays record every frame.
  m.def(D == 2 ? "step_worlds_2d" : "step_worlds_3d",
        [](const std::vector<W*>& worlds, float dt, int frames, int threads, std::optional<py::array_t<float>> positions,
           std::optional<py::array_t<float>> velocities) {
    if (frames < 0) throw std::invalid_argument("frames must be >= 0, got " + std::to_string(frames));
    std::vector<W*> sorted(worlds);
    std::sort(sorted.begin(), sorted.end());
    if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end())
      throw std::invalid_argument("worlds must be distinct (one world twice would be stepped by two threads)");
    const std::size_t count = worlds.size(), particles = count ? worlds[0]->particles().size() : 0;
    for (std::size_t k = 0; k < count; ++k) {
      require_idle(*worlds[k]);
      if (worlds[k]->particles().size() != particles)
        throw std::invalid_argument("worlds[" + std::to_string(k) + "] has " + std::to_string(worlds[k]->particles().size()) +
                                    " particles, worlds[0] has " + std::to_string(particles));
    }
    float* record[2] = {nullptr, nullptr};
    std::optional<py::array_t<float>>* outs[2] = {&positions, &velocities};
    for (int r = 0; r < 2; ++r) {
      if (!*outs[r]) continue;
      py::array_t<float>& a = **outs[r];
      const bool fits = a.ndim() == 4 && static_cast<std::size_t>(a.shape(0)) == count && a.shape(1) == frames &&
                        static_cast<std::size_t>(a.shape(2)) == particles && a.shape(3) == D &&
                        (a.flags() & py::array::c_style) && a.writeable();
      if (!fits) throw std::invalid_argument(std::string(r == 0 ? "positions" : "velocities") +
                                             " must be a writeable C-contiguous float32 array of shape (worlds, frames, particles, D)");
      record[r] = a.mutable_data();
    }
    std::vector<World<D>*> engines(worlds.begin(), worlds.end());
    for (W* w : worlds) w->stepping = true;
    struct Done {
      const std::vector<W*>& worlds;
      ~Done() { for (W* w : worlds) w->stepping = false; }  // with the GIL held again
    } done{worlds};
    py::gil_scoped_release release;
    const std::size_t frame_size = particles * D;
    step_worlds<D>(engines.data(), count, dt, frames, threads, [&](std::size_t k, int f) {
      const std::size_t at = (k * static_cast<std::size_t>(frames) + static_cast<std::size_t>(f)) * frame_size;
      if (record[0]) std::copy(engines[k]->particles().position.begin(), engines[k]->particles().position.end(), record[0] + at);
      if (record[1]) engines[k]->get_velocities(record[1] + at);
    });
  }, py::arg("worlds"), py::arg("dt"), py::arg("frames"), py::arg("threads"), py::arg("positions") = py::none(),
     py::arg("velocities") = py::none());
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  // The one source of the defaults: world.py's signature and the scene reader take theirs here.
  m.def("default_settings", [](int dim) {
    if (dim != 2 && dim != 3) throw std::invalid_argument("dim must be 2 or 3, got " + std::to_string(dim));
    return dim == 2 ? settings_dict<2>(WorldSettings{}) : settings_dict<3>(WorldSettings{});
  }, py::arg("dim"));
  m.def("signed_distance_from_mask", [](const py::array& mask, float cell_size, float band, std::int32_t smoothing) {
    Array<std::uint8_t> solid(mask.attr("astype")("uint8"));
    auto build = [&](auto field) {
      constexpr int D = static_cast<int>(std::tuple_size_v<decltype(field.dims)>);
      for (int k = 0; k < D; ++k) field.dims[k] = solid.shape(k);
      field.cell_size = cell_size, field.band = band, field.smoothing = smoothing;
      field.solid.assign(solid.data(), solid.data() + solid.size());
      for (std::uint8_t v : field.solid)
        if (v > 1) throw std::invalid_argument("mask must hold 0 / 1 (or booleans)");
      {
        py::gil_scoped_release release;
        signed_distance_from_mask<D>(field);
      }
      return field_array<D>(field, field.values);
    };
    if (solid.ndim() == 2) return build(SampledField<2>{});
    if (solid.ndim() == 3) return build(SampledField<3>{});
    throw std::invalid_argument("mask must be a 2D or 3D array, got " + std::to_string(solid.ndim()) + " dimensions");
  }, py::arg("mask"), py::arg("cell_size"), py::arg("band"), py::arg("smoothing"),
     "Signed distances (negative inside) of the nodes of an occupancy mask, clamped to +-band, smoothed.");
  m.def("signed_distance_from_polygon", [](Array<float> xy, std::vector<std::int64_t> ring_sizes, Array<float> origin,
                                           float cell_size, std::array<std::int64_t, 2> shape, float band) {
    SampledField<2> field = empty_field<2>(origin, cell_size, shape, band);
    const std::vector<float> vertices(xy.data(), xy.data() + xy.size());
    {
      py::gil_scoped_release release;
      signed_distance_from_polygon(field, vertices, ring_sizes);
    }
    return field_array<2>(field, field.values);
  }, py::arg("xy"), py::arg("ring_sizes"), py::arg("origin"), py::arg("cell_size"), py::arg("shape"), py::arg("band"),
     "Signed distances of a grid of nodes to a polygon (closed rings, even-odd inside).");
  m.def("signed_distance_from_mesh", [](Array<float> xyz, Array<std::int64_t> triangles, Array<float> origin,
                                        float cell_size, std::array<std::int64_t, 3> shape, float band) {
    SampledField<3> field = empty_field<3>(origin, cell_size, shape, band);
    const std::vector<float> vertices(xyz.data(), xyz.data() + xyz.size());
    const std::vector<std::int64_t> indices(triangles.data(), triangles.data() + triangles.size());
    {
      py::gil_scoped_release release;
      signed_distance_from_mesh(field, vertices, indices);
    }
    return field_array<3>(field, field.values);
  }, py::arg("xyz"), py::arg("triangles"), py::arg("origin"), py::arg("cell_size"), py::arg("shape"), py::arg("band"),
     "Signed distances of a grid of nodes to a closed triangle mesh, exact within band, clamped beyond.");
  m.def("snapshot_dimension", [](const py::bytes& data) {
    const std::string_view text = data;
    return snapshot_dimension(reinterpret_cast<const std::uint8_t*>(text.data()), text.size());
  }, py::arg("data"));
  m.doc() = "verletpp's C++ engine (use the verletpp package, not this module directly).";
  bind_world<2>(m, "World2");
  bind_world<3>(m, "World3");
#ifdef _OPENMP
  m.attr("openmp") = true;
#else
  m.attr("openmp") = false;
#endif
}
