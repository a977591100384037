#pragma once
/// The solve order that lets a constraint type's rows run in parallel.
#include <cstdint>
#include <vector>

namespace verletpp {

/// Rows grouped by colour so that no two rows of a colour share a particle. The order is a
/// function of the data alone, so any thread count gives the same bits.
struct ColouredOrder {
  std::vector<std::int32_t> order;
  std::vector<std::int32_t> colour_begin;  // colour c is order[colour_begin[c] .. colour_begin[c+1])
  bool dirty = true;
};

}  // namespace verletpp
