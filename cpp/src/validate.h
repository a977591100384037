#pragma once
// Input checks shared by the world's add_* functions: they throw before anything changes.
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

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

inline void require_positive(float value, const std::string& what) {
  require(std::isfinite(value) && value > 0.0f, what + " must be finite and > 0, got " + number(value));
}

}  // namespace verletpp
