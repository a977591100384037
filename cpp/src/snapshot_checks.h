#pragma once
// The checks a snapshot's contents pass before a world takes them (world_snapshot.cpp and
// each constraint store's check_snapshot_*): sizes, rows and offsets in range, values the
// solver assumes. Each throws std::invalid_argument("snapshot: ...").
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "verletpp/id_map.h"

namespace verletpp::snapshot {

[[noreturn]] inline void fail(const std::string& why) { throw std::invalid_argument("snapshot: " + why); }

template <typename T> void require_size(const std::vector<T>& v, std::size_t n, const char* what) {
  if (v.size() != n)
    fail(std::string(what) + " has " + std::to_string(v.size()) + " entries, expected " + std::to_string(n));
}

template <typename T> void require_rows(const std::vector<T>& rows, std::size_t n, const char* what) {
  for (T r : rows)
    if (r < 0 || static_cast<std::uint64_t>(r) >= n) fail(std::string(what) + " refers to a row out of range");
}

/// A CSR offset array over `total` entries: starts at 0, never decreases, ends at total.
inline void require_offsets(const std::vector<std::int32_t>& begin, std::size_t total, const char* what) {
  if (begin.empty() || begin.front() != 0 || static_cast<std::size_t>(begin.back()) != total) fail(std::string(what) + " is malformed");
  for (std::size_t k = 1; k < begin.size(); ++k)
    if (begin[k] < begin[k - 1]) fail(std::string(what) + " is malformed");
}

/// Every value passes `ok` (finite, in range): the solver assumes what add_* checks.
template <typename T, typename Ok> void require_all(const std::vector<T>& values, Ok ok, const char* what) {
  for (const T& v : values)
    if (!ok(v)) fail(std::string(what) + " holds a value out of range");
}
inline bool finite(float v) { return std::isfinite(v); }
inline bool finite_at_least_0(float v) { return std::isfinite(v) && v >= 0.0f; }

inline void require_ids(const IdMap& ids, std::size_t n, const char* what) {
  if (ids.size() != n || !ids.consistent()) fail(std::string("the ids of ") + what + " are inconsistent");
}

}  // namespace verletpp::snapshot
