#pragma once
// Input checks shared by the world's add_* functions: they throw before anything changes.
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/LU>

#include "verletpp/id_map.h"
#include "verletpp/math.h"

namespace verletpp {

/// One element of an array argument, spelled "name[index]" only when a message needs it:
/// a check that passes builds no text (adding 1M particles spent 2.9 s making messages).
struct Element {
  const char* name;
  std::size_t index;
  std::string text() const { return std::string(name) + "[" + std::to_string(index) + "]"; }
  operator std::string() const { return text(); }
};

inline Element element(const char* name, std::size_t index) { return {name, index}; }
inline std::string operator+(const Element& e, const std::string& rest) { return e.text() + rest; }
inline std::string operator+(const Element& e, const char* rest) { return e.text() + rest; }
inline std::string operator+(const std::string& first, const Element& e) { return first + e.text(); }
inline std::string describe(const std::string& what) { return what; }
inline std::string describe(const Element& what) { return what.text(); }

inline std::string number(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

inline void require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

template <typename What> void require_finite(float value, const What& what) {
  if (!std::isfinite(value)) throw std::invalid_argument(describe(what) + " must be finite, got " + number(value));
}

/// Bounds that keep float32 arithmetic finite: squares of coordinate differences (4e18, far
/// below float's 3.4e38), a frame's motion, an XPBD compliance over h^2. A value past them is
/// refused here instead of turning into inf or NaN a few frames later.
inline constexpr float kMaxCoordinate = 1e9f;   // m: positions, pin targets, collider geometry, radii, lengths
inline constexpr float kMaxSpeed = 1e9f;        // m/s
inline constexpr float kMaxCompliance = 1e20f;  // m/N, rad/(N m), ...
inline constexpr float kMinFrameDt = 1e-6f, kMaxFrameDt = 1e3f;  // s (h^2 and 1 / h^2 stay normal floats)

/// A frame length as step and advance take it.
inline void require_frame_dt(double dt) {
  if (!(dt >= kMinFrameDt && dt <= kMaxFrameDt))
    throw std::invalid_argument("dt must be in [" + number(kMinFrameDt) + ", " + number(kMaxFrameDt) + "] s, got " + number(dt));
}

template <typename What> void require_bounded(float value, float bound, const What& what, const char* unit) {
  if (!(std::isfinite(value) && std::abs(value) <= bound))
    throw std::invalid_argument(describe(what) + " must be finite and within +-" + number(bound) + " " + unit +
                                ", got " + number(value));
}
template <typename What> void require_coordinate(float value, const What& what) {
  require_bounded(value, kMaxCoordinate, what, "m");
}
template <typename What> void require_speed(double value, const What& what) {
  require_bounded(static_cast<float>(value), kMaxSpeed, what, "m/s");
}
template <typename What> void require_compliance(float value, const What& what) {
  if (!(std::isfinite(value) && value >= 0.0f && value <= kMaxCompliance))
    throw std::invalid_argument(describe(what) + " must be in [0, " + number(kMaxCompliance) + "], got " + number(value));
}

template <typename What> void require_finite_at_least(float value, float minimum, const What& what) {
  if (!(std::isfinite(value) && value >= minimum))
    throw std::invalid_argument(describe(what) + " must be finite and >= " + number(minimum) + ", got " + number(value));
}

/// keep[row] = false for the row of each listed id; throws std::out_of_range naming
/// argument[k] for an unknown id, before anything is changed.
inline std::vector<bool> keep_all_but(const IdMap& ids, const std::int64_t* remove, std::size_t count,
                                      const char* argument, const char* what) {
  std::vector<bool> keep(ids.size(), true);
  for (std::size_t k = 0; k < count; ++k) {
    const std::int64_t row = ids.index_of(remove[k]);
    if (row < 0)
      throw std::out_of_range(element(argument, k) + ": no " + what + " with id " + std::to_string(remove[k]));
    keep[static_cast<std::size_t>(row)] = false;
  }
  return keep;
}

template <typename What> void require_positive(float value, const What& what) {
  if (!(std::isfinite(value) && value > 0.0f))
    throw std::invalid_argument(describe(what) + " must be finite and > 0, got " + number(value));
}

/// A proper rotation: finite, orthonormal within 1e-4, determinant +1 (not a reflection).
template <int D> bool is_rotation(const Mat<D>& r) {
  return r.allFinite() && (r.transpose() * r - Mat<D>::Identity()).cwiseAbs().maxCoeff() < 1e-4f &&
         r.determinant() > 0.0f;
}

template <int D> void require_rotation(const Mat<D>& r, const char* name) {
  for (int i = 0; i < D; ++i)
    for (int j = 0; j < D; ++j) require_finite(r(i, j), name);
  require(is_rotation<D>(r), std::string(name) + " must be a proper rotation matrix");
}

}  // namespace verletpp
