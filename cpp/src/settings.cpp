#include "verletpp/settings.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace verletpp {

void WorldSettings::validate() const {
  for (int k = 0; k < 3; ++k)
    if (!(std::abs(gravity[k]) <= 1e9f))
      throw std::invalid_argument("gravity must be finite and within +-1e9 m/s^2, got component " + std::to_string(k) + " = " +
                                  std::to_string(gravity[k]));
  // The upper bounds keep a frame's time bounded (a typo of 10**9 substeps would never return).
  if (substeps < 1 || substeps > kMaxSubsteps)
    throw std::invalid_argument("substeps must be in [1, " + std::to_string(kMaxSubsteps) + "], got " + std::to_string(substeps));
  if (iterations < 0 || iterations > kMaxIterations)
    throw std::invalid_argument("iterations must be in [0, " + std::to_string(kMaxIterations) + "], got " + std::to_string(iterations));
  if (threads < 0 || threads > kMaxThreads)
    throw std::invalid_argument("threads must be in [0, " + std::to_string(kMaxThreads) + "] (0 = all), got " + std::to_string(threads));
  if (parallel_min_items < 0)
    throw std::invalid_argument("parallel_min_items must be >= 0 (0 = automatic), got " + std::to_string(parallel_min_items));
  if (!std::isfinite(damping) || damping < 0.0f) throw std::invalid_argument("damping must be finite and >= 0, got " + std::to_string(damping));
  if (!std::isfinite(cell_size) || cell_size < 0.0f) throw std::invalid_argument("cell_size must be finite and >= 0 (0 = auto), got " + std::to_string(cell_size));
  if (!std::isfinite(restitution_threshold) || restitution_threshold < 0.0f)
    throw std::invalid_argument("restitution_threshold must be finite and >= 0, got " + std::to_string(restitution_threshold));
  if (std::isnan(max_push_speed) || max_push_speed < 0.0f)
    throw std::invalid_argument("max_push_speed must be >= 0 (inf = unlimited), got " + std::to_string(max_push_speed));
  if (!std::isfinite(contact_hertz) || contact_hertz <= 0.0f)
    throw std::invalid_argument("contact_hertz must be finite and > 0, got " + std::to_string(contact_hertz));
  if (!std::isfinite(sleep_speed) || sleep_speed < 0.0f)
    throw std::invalid_argument("sleep_speed must be finite and >= 0, got " + std::to_string(sleep_speed));
  if (!std::isfinite(sleep_time) || sleep_time < 0.0f)
    throw std::invalid_argument("sleep_time must be finite and >= 0, got " + std::to_string(sleep_time));
  if (!std::isfinite(contact_damping_ratio) || contact_damping_ratio < 0.0f)
    throw std::invalid_argument("contact_damping_ratio must be finite and >= 0, got " + std::to_string(contact_damping_ratio));
}

}  // namespace verletpp
