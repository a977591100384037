// Batches: parallel over worlds, inline inside each (see batch.h).
#include "verletpp/batch.h"

#include <exception>
#include <vector>

#include "parallel.h"

namespace verletpp {

template <int D>
void step_worlds(World<D>* const* worlds, std::size_t count, float dt, int frames, int threads,
                 const std::function<void(std::size_t, int)>& after_frame) {
  std::vector<std::exception_ptr> errors(count);
  const int nt = std::max(1, std::min<int>(threads > 0 ? threads : available_threads(), static_cast<int>(count)));
  auto run = [&](std::int64_t k) {
    inside_batch = true;
    try {
      for (int f = 0; f < frames; ++f) {
        worlds[k]->step(dt);
        if (after_frame) after_frame(static_cast<std::size_t>(k), f);
      }
    } catch (...) {
      errors[k] = std::current_exception();
    }
    inside_batch = false;
  };
  const std::int64_t n = static_cast<std::int64_t>(count);
  if (nt == 1) {
    for (std::int64_t k = 0; k < n; ++k) run(k);
  } else {
    // Worlds handed out one at a time: a busy core takes fewer, and no result depends on which.
#pragma omp parallel for schedule(dynamic, 1) num_threads(nt)
    for (std::int64_t k = 0; k < n; ++k) run(k);
  }
  for (const std::exception_ptr& error : errors)
    if (error) std::rethrow_exception(error);
}

template void step_worlds<2>(World<2>* const*, std::size_t, float, int, int, const std::function<void(std::size_t, int)>&);
template void step_worlds<3>(World<3>* const*, std::size_t, float, int, int, const std::function<void(std::size_t, int)>&);

}  // namespace verletpp
