#pragma once
/// Small fixed-size vector types shared by every stage.
#include <Eigen/Core>
#include <cstdint>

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
