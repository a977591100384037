#pragma once
// Stage times for World::stats: one clock read at each boundary between stages. A read
// costs about 30 ns, and a substep crosses a dozen boundaries, a few percent of a small
// scene's frame when each stage read the clock at both of its ends.
#include <chrono>

namespace verletpp {

struct StageClock {
  using Clock = std::chrono::steady_clock;
  Clock::time_point last = Clock::now();

  /// Milliseconds since the last lap (or the start), and a new lap from now.
  double lap() {
    const Clock::time_point now = Clock::now();
    const double ms = std::chrono::duration<double, std::milli>(now - last).count();
    last = now;
    return ms;
  }
};

}  // namespace verletpp
