#pragma once
/// Many worlds stepped at once (parameter sweeps, training data, reinforcement learning).
#include <cstddef>
#include <functional>

#include "verletpp/world.h"

namespace verletpp {

/// Steps `count` distinct worlds `frames` frames of length dt each, spread over `threads`
/// threads by world (0 = all): each world runs on one thread, so its bits are exactly those
/// of stepping it alone, whatever the thread count. `after_frame(world, frame)` runs on the
/// stepping thread after each of a world's frames (frame counts from 0), e.g. to record it.
/// Every world is stepped; if some throw, the first error by world index is rethrown after.
template <int D>
void step_worlds(World<D>* const* worlds, std::size_t count, float dt, int frames, int threads,
                 const std::function<void(std::size_t, int)>& after_frame = nullptr);

}  // namespace verletpp
