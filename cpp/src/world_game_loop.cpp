// Fixed frames in a variable-rate game loop, and drawing between them (World::advance,
// World::interpolated_positions, World::interpolated_rotations).
//
// A game renders at whatever rate it gets and the physics steps at a fixed one: advance
// turns the real time since the last call into whole frames (an accumulator, capped so that
// a slow frame cannot snowball into ever more physics per frame: the "spiral of death") and
// keeps where everything was when the last of them began, so that drawing can blend the last
// two frames by the fraction of a frame left over.
#include <cmath>
#include <stdexcept>
#include <string>

#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

void require_alpha(float alpha) {
  if (!(alpha >= 0.0f && alpha <= 1.0f)) throw std::invalid_argument("alpha must be in [0, 1], got " + number(alpha));
}

}  // namespace

template <int D> int World<D>::take_frames(double real_seconds, double dt, int max_frames) {
  if (!(std::isfinite(real_seconds) && real_seconds >= 0.0))
    throw std::invalid_argument("real_seconds must be finite and >= 0, got " + number(real_seconds));
  require_frame_dt(dt);
  if (max_frames < 1 || max_frames > 1000)
    throw std::invalid_argument("max_frames must be in [1, 1000], got " + std::to_string(max_frames));
  const double frame = dt;  // double: a frame's time, not a float32 of it, accumulates
  double accumulated = accumulated_seconds_ + real_seconds;
  double whole = std::floor(accumulated / frame);
  if (whole > max_frames) {  // a stall: run the cap, keep less than a frame
    whole = max_frames;
    accumulated = max_frames * frame + std::fmod(accumulated, frame);
  }
  accumulated_seconds_ = accumulated - whole * frame;
  return static_cast<int>(whole);
}

template <int D> void World<D>::note_frame_start() {
  frame_start_positions_ = particles_.position;
  frame_start_rotations_ = constraints_.shapes.rotation;
}

template <int D> double World<D>::frame_fraction(double dt) const {
  return std::min(std::max(accumulated_seconds_ / dt, 0.0), std::nextafter(1.0, 0.0));
}

template <int D> double World<D>::advance(double real_seconds, double dt, int max_frames) {
  const int frames = take_frames(real_seconds, dt, max_frames);
  if (frames > 0) {
    step(static_cast<float>(dt), frames - 1);
    note_frame_start();
    step(static_cast<float>(dt), 1);
  }
  return frame_fraction(dt);
}

template <int D> void World<D>::interpolated_positions(float alpha, float* out) const {
  require_alpha(alpha);
  const std::vector<float>& end = particles_.position;
  const std::vector<float>& start = frame_start_positions_;
  if (start.size() != end.size() || alpha == 1.0f) {
    std::copy(end.begin(), end.end(), out);
    return;
  }
  for (std::size_t k = 0; k < end.size(); ++k) out[k] = start[k] + alpha * (end[k] - start[k]);
}

template <int D> void World<D>::interpolated_rotations(float alpha, float* out) const {
  require_alpha(alpha);
  const std::vector<float>& end = constraints_.shapes.rotation;
  const std::vector<float>& start = frame_start_rotations_;
  if (start.size() != end.size() || alpha == 1.0f) {
    std::copy(end.begin(), end.end(), out);
    return;
  }
  if constexpr (D == 2) {
    constexpr float kPi = 3.14159265358979f;
    for (std::size_t g = 0; g < end.size(); ++g) {
      const float turn = std::remainder(end[g] - start[g], 2.0f * kPi);  // the shorter way round
      out[g] = start[g] + alpha * turn;
    }
  } else {
    for (std::size_t g = 0; g < end.size(); g += 4) {
      float dot = 0.0f;
      for (int k = 0; k < 4; ++k) dot += start[g + k] * end[g + k];
      const float sign = dot < 0.0f ? -1.0f : 1.0f;  // q and -q are one rotation: take the nearer
      float norm = 0.0f;
      for (int k = 0; k < 4; ++k) {
        out[g + k] = (1.0f - alpha) * start[g + k] + alpha * sign * end[g + k];
        norm += out[g + k] * out[g + k];
      }
      norm = std::sqrt(norm);
      for (int k = 0; k < 4; ++k) out[g + k] /= norm;
    }
  }
}

#define VERLETPP_INSTANTIATE(D)                                                 \
  template double World<D>::advance(double, double, int);                      \
  template int World<D>::take_frames(double, double, int);                     \
  template void World<D>::note_frame_start();                                  \
  template double World<D>::frame_fraction(double) const;                      \
  template void World<D>::interpolated_positions(float, float*) const;         \
  template void World<D>::interpolated_rotations(float, float*) const;
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
