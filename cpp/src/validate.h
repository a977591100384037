#pragma once
// Input checks shared by the world's add_* functions: they throw before anything changes.
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "verletpp/id_map.h"

namespace verletpp {

/// "name[index]" for messages about one element of an array argument.
inline std::string element(const char* name, std::size_t index) {
  return std::string(name) + "[" + std::to_string(index) + "]";
}

inline std::string number(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

inline void require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

inline void require_finite(float value, const std::string& what) {
  require(std::isfinite(value), what + " must be finite, got " + number(value));
}

inline void require_finite_at_least(float value, float minimum, const std::string& what) {
  require(std::isfinite(value) && value >= minimum, what + " must be finite and >= " + number(minimum) + ", got " + number(value));
}

/// keep[row] = false for the row of each listed id; throws std::out_of_range naming
/// argument[k] for an unknown id, before anything is changed.
inline std::vector<bool> keep_all_but(const IdMap& ids, const std::int64_t* remove, std::size_t count,
                                      const char* argument, const char* what) {
  std::vector<bool> keep(ids.size(), true);
  for (std::size_t k = 0; k < count; ++k) {
    const std::int64_t row = ids.index_of(remove[k]);
    if (row < 0) throw std::out_of_range(element(argument, k) + ": no " + what + " with id " + std::to_string(remove[k]));
    keep[static_cast<std::size_t>(row)] = false;
  }
  return keep;
}

inline void require_positive(float value, const std::string& what) {
  require(std::isfinite(value) && value > 0.0f, what + " must be finite and > 0, got " + number(value));
}

}  // namespace verletpp
