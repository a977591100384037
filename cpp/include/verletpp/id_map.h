#pragma once
/// Stable integer ids over rows that move when earlier rows are removed.
#include <cstdint>
#include <stdexcept>
#include <vector>

namespace verletpp {

/// Rows are stored densely; ids are handed out in increasing order and never reused.
/// Removal compacts the rows while keeping their relative order, so memory order (and
/// with it every solve order) stays a function of the data alone. Ids and rows are kept as
/// 32-bit numbers (8 bytes per particle, not 16): at most 2^31 - 1 ids per map.
class IdMap {
 public:
  static constexpr std::int64_t max_ids = 2147483647;

  /// Appends `count` rows and returns the first new id.
  std::int64_t append(std::size_t count) {
    const std::int64_t first = static_cast<std::int64_t>(index_of_id_.size());
    if (static_cast<std::int64_t>(count) > max_ids - first)
      throw std::length_error("more than 2^31 - 1 ids in one world");
    for (std::size_t k = 0; k < count; ++k) {
      index_of_id_.push_back(static_cast<std::int32_t>(id_of_row_.size()));
      id_of_row_.push_back(static_cast<std::int32_t>(first + static_cast<std::int64_t>(k)));
    }
    return first;
  }
  /// Row of `id`, or -1 when the id was never issued or was removed.
  std::int64_t index_of(std::int64_t id) const {
    if (id < 0 || id >= static_cast<std::int64_t>(index_of_id_.size())) return -1;
    return index_of_id_[static_cast<std::size_t>(id)];
  }
  std::int64_t id_of(std::size_t row) const { return id_of_row_[row]; }
  const std::vector<std::int32_t>& ids() const { return id_of_row_; }
  std::size_t size() const { return id_of_row_.size(); }
  std::int64_t issued() const { return static_cast<std::int64_t>(index_of_id_.size()); }

  /// f(arrays of each map...) for each of the two arrays: how snapshots read and write maps.
  template <typename F, typename... Maps> static void fields(F&& f, Maps&... maps) {
    f(maps.id_of_row_...);
    f(maps.index_of_id_...);
  }
  /// True when the two arrays agree (a map read from outside is checked with it).
  bool consistent() const {
    std::size_t live = 0;
    for (std::size_t id = 0; id < index_of_id_.size(); ++id) {
      const std::int32_t row = index_of_id_[id];
      if (row == -1) continue;
      if (row < 0 || static_cast<std::size_t>(row) >= id_of_row_.size() || id_of_row_[row] != static_cast<std::int32_t>(id))
        return false;
      ++live;
    }
    return live == id_of_row_.size();
  }

  /// Drops the rows with keep[row] == false. Returns old row -> new row (-1 if dropped),
  /// which the caller applies to its own arrays and to anything that stores rows.
  std::vector<std::int64_t> compact(const std::vector<bool>& keep) {
    std::vector<std::int64_t> remap(id_of_row_.size(), -1);
    std::size_t next = 0;
    for (std::size_t row = 0; row < id_of_row_.size(); ++row) {
      const std::int32_t id = id_of_row_[row];
      if (keep[row]) {
        remap[row] = static_cast<std::int64_t>(next);
        id_of_row_[next] = id;
        index_of_id_[static_cast<std::size_t>(id)] = static_cast<std::int32_t>(next);
        ++next;
      } else {
        index_of_id_[static_cast<std::size_t>(id)] = -1;
      }
    }
    id_of_row_.resize(next);
    return remap;
  }

 private:
  std::vector<std::int32_t> id_of_row_;
  std::vector<std::int32_t> index_of_id_;  // -1 once removed
};

/// Keeps the entries of a per-row array whose remap entry is not -1 (in place, order kept).
template <typename T, typename Remap>
void compact_rows(std::vector<T>& values, const Remap& remap, std::size_t width = 1) {
  std::size_t next = 0;
  for (std::size_t row = 0; row < remap.size(); ++row) {
    if (remap[row] < 0) continue;
    for (std::size_t k = 0; k < width; ++k) values[next * width + k] = values[row * width + k];
    ++next;
  }
  values.resize(next * width);
}

/// Keeps the ranges (groups) with keep[g]: `begin` has one entry per range plus one, and
/// each per-item array holds its width of values per item of a range.
struct RangeCompactor {
  std::vector<std::int32_t>& begin;
  const std::vector<bool>& keep;
  template <typename T> void items(std::vector<T>& values, std::size_t width) const {
    std::size_t next = 0;
    for (std::size_t g = 0; g + 1 < begin.size(); ++g) {
      if (!keep[g]) continue;
      for (std::size_t k = begin[g] * width; k < begin[g + 1] * width; ++k) values[next++] = values[k];
    }
    values.resize(next);
  }
  void offsets() const {
    std::vector<std::int32_t> out{0};
    for (std::size_t g = 0; g + 1 < begin.size(); ++g)
      if (keep[g]) out.push_back(out.back() + begin[g + 1] - begin[g]);
    begin = out;
  }
};

/// The key of an unordered pair of ids, as collision exclusions keep it: min << 32 | max.
inline std::uint64_t pair_key(std::int64_t a, std::int64_t b) {
  const std::uint64_t lo = static_cast<std::uint64_t>(a < b ? a : b), hi = static_cast<std::uint64_t>(a < b ? b : a);
  return (lo << 32) | hi;
}

/// Maps `count` particle rows through a particle removal's remap (-1 = removed), in place;
/// returns whether every one survived. Constraint stores follow their particles with it.
template <typename Row, typename Remap> bool remap_rows(Row* rows, std::size_t count, const Remap& remap) {
  bool all = true;
  for (std::size_t k = 0; k < count; ++k) {
    const auto row = remap[static_cast<std::size_t>(rows[k])];
    all = all && row >= 0;
    rows[k] = static_cast<Row>(row);
  }
  return all;
}

}  // namespace verletpp
