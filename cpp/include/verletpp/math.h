#pragma once
/// Small fixed-size vector types shared by every stage.
#include <Eigen/Core>
#include <cstdint>

/// For the small functions every contact evaluates (a collider's distance, its bounds test):
/// the inliner otherwise gives up on them inside the larger pass bodies (measured: 20% of the
/// reference frame).
/// The same for a lambda (written after its parameter list). Sanitized builds define
/// VERLETPP_NO_FORCED_INLINE: their speed does not matter and forced inlining of instrumented
/// code makes them compile for minutes a file.
#if defined(VERLETPP_NO_FORCED_INLINE)
#define VERLETPP_ALWAYS_INLINE inline
#define VERLETPP_ALWAYS_INLINE_LAMBDA
#elif defined(__GNUC__) || defined(__clang__)
#define VERLETPP_ALWAYS_INLINE __attribute__((always_inline)) inline
#define VERLETPP_ALWAYS_INLINE_LAMBDA __attribute__((always_inline))
#elif defined(_MSC_VER)
#define VERLETPP_ALWAYS_INLINE __forceinline
#define VERLETPP_ALWAYS_INLINE_LAMBDA
#else
#define VERLETPP_ALWAYS_INLINE inline
#define VERLETPP_ALWAYS_INLINE_LAMBDA
#endif

namespace verletpp {

template <int D> using Vec = Eigen::Matrix<float, D, 1>;
template <int D> using Mat = Eigen::Matrix<float, D, D>;

/// A row of an (N, D) row-major float array seen as a vector, without a copy.
template <int D> inline Eigen::Map<Vec<D>> row(float* data, std::size_t i) {
  return Eigen::Map<Vec<D>>(data + i * D);
}
template <int D> inline Eigen::Map<const Vec<D>> row(const float* data, std::size_t i) {
  return Eigen::Map<const Vec<D>>(data + i * D);
}

/// The normal used wherever a direction is undefined (zero gradient, zero-length
/// segment): "up", i.e. +y, so that degenerate cases resolve the way gravity expects.
template <int D> inline Vec<D> fallback_normal() {
  Vec<D> n = Vec<D>::Zero();
  n[1] = 1.0f;
  return n;
}

}  // namespace verletpp
