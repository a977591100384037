#pragma once
// Four float lanes, for the batched contact passes, the distance and bounds tests of the
// searches, integration and the checks on a kept list.
// SSE2 where the target has it (every x86-64), plain loops elsewhere. Each operation is the
// IEEE operation lane by lane, so both give the bits the scalar code would; `max(a, b)` and
// `min(a, b)` are std::max and std::min exactly (NaN and signed zero included).
#include <cmath>
#include <cstdint>
#include <cstring>

#include "verletpp/math.h"  // VERLETPP_ALWAYS_INLINE

// VERLETPP_LANES_SCALAR forces the plain loops (the test that both give the same bits).
#if !defined(VERLETPP_LANES_SCALAR) && (defined(__SSE2__) || defined(_M_X64) || (defined(_M_IX86_FP) && _M_IX86_FP >= 2))
#define VERLETPP_LANES_SSE2 1
#include <emmintrin.h>  // and xmmintrin.h's _MM_TRANSPOSE4_PS
#endif

namespace verletpp {

#if VERLETPP_LANES_SSE2

struct Lanes {
  __m128 v;
  static Lanes all(float x) { return {_mm_set1_ps(x)}; }
  static Lanes of(float l0, float l1, float l2, float l3) { return {_mm_setr_ps(l0, l1, l2, l3)}; }
  static Lanes load(const float in[4]) { return {_mm_loadu_ps(in)}; }
  void store(float out[4]) const { _mm_storeu_ps(out, v); }
};
/// A lane mask: all bits set where true.
struct Mask {
  __m128 v;
  /// Bit l set where lane l is true.
  int bits() const { return _mm_movemask_ps(v); }
};

VERLETPP_ALWAYS_INLINE Lanes operator+(Lanes a, Lanes b) { return {_mm_add_ps(a.v, b.v)}; }
VERLETPP_ALWAYS_INLINE Lanes operator-(Lanes a, Lanes b) { return {_mm_sub_ps(a.v, b.v)}; }
VERLETPP_ALWAYS_INLINE Lanes operator*(Lanes a, Lanes b) { return {_mm_mul_ps(a.v, b.v)}; }
VERLETPP_ALWAYS_INLINE Lanes operator/(Lanes a, Lanes b) { return {_mm_div_ps(a.v, b.v)}; }
VERLETPP_ALWAYS_INLINE Lanes operator-(Lanes a) { return {_mm_xor_ps(_mm_set1_ps(-0.0f), a.v)}; }  // the sign bit flipped
VERLETPP_ALWAYS_INLINE Lanes sqrt(Lanes a) { return {_mm_sqrt_ps(a.v)}; }
VERLETPP_ALWAYS_INLINE Lanes abs(Lanes a) { return {_mm_andnot_ps(_mm_set1_ps(-0.0f), a.v)}; }  // the sign bit cleared
// _mm_max_ps(x, y) is x > y ? x : y, so std::max(a, b) = (a < b ? b : a) is max_ps(b, a).
VERLETPP_ALWAYS_INLINE Lanes max(Lanes a, Lanes b) { return {_mm_max_ps(b.v, a.v)}; }
// And std::min(a, b) = (b < a ? b : a) is min_ps(b, a).
VERLETPP_ALWAYS_INLINE Lanes min(Lanes a, Lanes b) { return {_mm_min_ps(b.v, a.v)}; }
VERLETPP_ALWAYS_INLINE Mask operator<(Lanes a, Lanes b) { return {_mm_cmplt_ps(a.v, b.v)}; }
VERLETPP_ALWAYS_INLINE Mask operator>(Lanes a, Lanes b) { return {_mm_cmpgt_ps(a.v, b.v)}; }
VERLETPP_ALWAYS_INLINE Mask operator>=(Lanes a, Lanes b) { return {_mm_cmpge_ps(a.v, b.v)}; }
VERLETPP_ALWAYS_INLINE Mask operator==(Lanes a, Lanes b) { return {_mm_cmpeq_ps(a.v, b.v)}; }
VERLETPP_ALWAYS_INLINE Mask operator&(Mask a, Mask b) { return {_mm_and_ps(a.v, b.v)}; }
VERLETPP_ALWAYS_INLINE Mask operator|(Mask a, Mask b) { return {_mm_or_ps(a.v, b.v)}; }
/// m ? a : b, lane by lane.
VERLETPP_ALWAYS_INLINE Lanes select(Mask m, Lanes a, Lanes b) { return {_mm_or_ps(_mm_and_ps(m.v, a.v), _mm_andnot_ps(m.v, b.v))}; }
/// a and not m, lane by lane.
VERLETPP_ALWAYS_INLINE Mask and_not(Mask a, Mask m) { return {_mm_andnot_ps(m.v, a.v)}; }

#else

struct Lanes {
  float v[4];
  static Lanes all(float x) { return {{x, x, x, x}}; }
  static Lanes of(float l0, float l1, float l2, float l3) { return {{l0, l1, l2, l3}}; }
  static Lanes load(const float in[4]) { return {{in[0], in[1], in[2], in[3]}}; }
  void store(float out[4]) const {
    for (int l = 0; l < 4; ++l) out[l] = v[l];
  }
};
struct Mask {
  bool v[4];
  int bits() const { return v[0] | v[1] << 1 | v[2] << 2 | v[3] << 3; }
};

template <typename F> VERLETPP_ALWAYS_INLINE Lanes each(F f) {
  Lanes out;
  for (int l = 0; l < 4; ++l) out.v[l] = f(l);
  return out;
}
template <typename F> VERLETPP_ALWAYS_INLINE Mask each_mask(F f) {
  Mask out;
  for (int l = 0; l < 4; ++l) out.v[l] = f(l);
  return out;
}
VERLETPP_ALWAYS_INLINE Lanes operator+(Lanes a, Lanes b) { return each([&](int l) { return a.v[l] + b.v[l]; }); }
VERLETPP_ALWAYS_INLINE Lanes operator-(Lanes a, Lanes b) { return each([&](int l) { return a.v[l] - b.v[l]; }); }
VERLETPP_ALWAYS_INLINE Lanes operator*(Lanes a, Lanes b) { return each([&](int l) { return a.v[l] * b.v[l]; }); }
VERLETPP_ALWAYS_INLINE Lanes operator/(Lanes a, Lanes b) { return each([&](int l) { return a.v[l] / b.v[l]; }); }
VERLETPP_ALWAYS_INLINE Lanes operator-(Lanes a) { return each([&](int l) { return -a.v[l]; }); }
VERLETPP_ALWAYS_INLINE Lanes sqrt(Lanes a) { return each([&](int l) { return std::sqrt(a.v[l]); }); }
VERLETPP_ALWAYS_INLINE Lanes abs(Lanes a) { return each([&](int l) { return std::fabs(a.v[l]); }); }
VERLETPP_ALWAYS_INLINE Lanes max(Lanes a, Lanes b) { return each([&](int l) { return a.v[l] < b.v[l] ? b.v[l] : a.v[l]; }); }
VERLETPP_ALWAYS_INLINE Lanes min(Lanes a, Lanes b) { return each([&](int l) { return b.v[l] < a.v[l] ? b.v[l] : a.v[l]; }); }
VERLETPP_ALWAYS_INLINE Mask operator<(Lanes a, Lanes b) { return each_mask([&](int l) { return a.v[l] < b.v[l]; }); }
VERLETPP_ALWAYS_INLINE Mask operator>(Lanes a, Lanes b) { return each_mask([&](int l) { return a.v[l] > b.v[l]; }); }
VERLETPP_ALWAYS_INLINE Mask operator>=(Lanes a, Lanes b) { return each_mask([&](int l) { return a.v[l] >= b.v[l]; }); }
VERLETPP_ALWAYS_INLINE Mask operator==(Lanes a, Lanes b) { return each_mask([&](int l) { return a.v[l] == b.v[l]; }); }
VERLETPP_ALWAYS_INLINE Mask operator&(Mask a, Mask b) { return each_mask([&](int l) { return a.v[l] && b.v[l]; }); }
VERLETPP_ALWAYS_INLINE Mask operator|(Mask a, Mask b) { return each_mask([&](int l) { return a.v[l] || b.v[l]; }); }
VERLETPP_ALWAYS_INLINE Lanes select(Mask m, Lanes a, Lanes b) { return each([&](int l) { return m.v[l] ? a.v[l] : b.v[l]; }); }
VERLETPP_ALWAYS_INLINE Mask and_not(Mask a, Mask m) { return each_mask([&](int l) { return a.v[l] && !m.v[l]; }); }

#endif

/// Lane l = get(l).
template <typename Get> VERLETPP_ALWAYS_INLINE Lanes lanes_of(Get get) {
  return Lanes::of(get(0), get(1), get(2), get(3));
}

/// The sum of u's D terms, lane by lane, as Eigen sums a fixed-size vector's terms (halves
/// first: u0 + (u1 + u2) in 3D), so that a batch gives the bits the one-pair code does.
template <int First, int Count, int D> VERLETPP_ALWAYS_INLINE Lanes sum_terms(const Lanes (&u)[D]) {
  if constexpr (Count == 1) {
    return u[First];
  } else {
    constexpr int half = Count / 2;
    return sum_terms<First, half>(u) + sum_terms<First + half, Count - half>(u);
  }
}
template <int D> VERLETPP_ALWAYS_INLINE Lanes sum(const Lanes (&u)[D]) { return sum_terms<0, D>(u); }

/// u . v lane by lane, the products summed as sum() does (Eigen's dot).
template <int D> VERLETPP_ALWAYS_INLINE Lanes dot(const Lanes (&u)[D], const Lanes (&v)[D]) {
  Lanes products[D];
  for (int k = 0; k < D; ++k) products[k] = u[k] * v[k];
  return sum<D>(products);
}

/// out[k] lane l = base[index[l] * D + k]: the D coordinates of four rows.
template <int D>
VERLETPP_ALWAYS_INLINE void load_rows(const float* base, const std::uint32_t (&index)[4], Lanes (&out)[D]) {
#if VERLETPP_LANES_SSE2
  if constexpr (D == 2) {  // a row is 8 bytes: two rows to a register, then one shuffle a coordinate
    auto two = [&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA {
      const __m128 low = _mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(base + 2 * index[l]));
      return _mm_loadh_pi(low, reinterpret_cast<const __m64*>(base + 2 * index[l + 1]));
    };
    const __m128 r01 = two(0), r23 = two(2);
    out[0].v = _mm_shuffle_ps(r01, r23, _MM_SHUFFLE(2, 0, 2, 0));
    out[1].v = _mm_shuffle_ps(r01, r23, _MM_SHUFFLE(3, 1, 3, 1));
    return;
  }
  if constexpr (D == 3) {  // a row is 12 bytes: x y as 8 and z as 4 make x y z 0, then a transpose
    __m128 r[4];
    for (int l = 0; l < 4; ++l) {
      const float* at = base + 3 * index[l];
      r[l] = _mm_movelh_ps(_mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(at)), _mm_load_ss(at + 2));
    }
    _MM_TRANSPOSE4_PS(r[0], r[1], r[2], r[3]);
    for (int k = 0; k < 3; ++k) out[k].v = r[k];
    return;
  }
#endif
  for (int k = 0; k < D; ++k)
    out[k] = Lanes::of(base[index[0] * D + k], base[index[1] * D + k], base[index[2] * D + k], base[index[3] * D + k]);
}

/// load_rows' inverse: writes all four rows.
template <int D>
VERLETPP_ALWAYS_INLINE void store_rows(float* base, const std::uint32_t (&index)[4], const Lanes (&in)[D]) {
#if VERLETPP_LANES_SSE2
  if constexpr (D == 2) {
    const __m128 r01 = _mm_unpacklo_ps(in[0].v, in[1].v), r23 = _mm_unpackhi_ps(in[0].v, in[1].v);
    _mm_storel_pi(reinterpret_cast<__m64*>(base + 2 * index[0]), r01);
    _mm_storeh_pi(reinterpret_cast<__m64*>(base + 2 * index[1]), r01);
    _mm_storel_pi(reinterpret_cast<__m64*>(base + 2 * index[2]), r23);
    _mm_storeh_pi(reinterpret_cast<__m64*>(base + 2 * index[3]), r23);
    return;
  }
  if constexpr (D == 3) {
    __m128 r[4] = {in[0].v, in[1].v, in[2].v, _mm_setzero_ps()};
    _MM_TRANSPOSE4_PS(r[0], r[1], r[2], r[3]);  // rows x y z 0
    for (int l = 0; l < 4; ++l) {
      float* at = base + 3 * index[l];
      _mm_storel_pi(reinterpret_cast<__m64*>(at), r[l]);
      _mm_store_ss(at + 2, _mm_movehl_ps(r[l], r[l]));
    }
    return;
  }
#endif
  for (int k = 0; k < D; ++k) {
    float lane[4];
    in[k].store(lane);
    for (int l = 0; l < 4; ++l) base[index[l] * D + k] = lane[l];
  }
}

/// load_rows of the four rows from `base` on, which lie one after the other: D loads of four
/// floats instead of four loads of a row each.
template <int D> VERLETPP_ALWAYS_INLINE void load_next_rows(const float* base, Lanes (&out)[D]) {
#if VERLETPP_LANES_SSE2
  if constexpr (D == 2) {
    const __m128 r01 = _mm_loadu_ps(base), r23 = _mm_loadu_ps(base + 4);
    out[0].v = _mm_shuffle_ps(r01, r23, _MM_SHUFFLE(2, 0, 2, 0));
    out[1].v = _mm_shuffle_ps(r01, r23, _MM_SHUFFLE(3, 1, 3, 1));
    return;
  }
  if constexpr (D == 3) {  // x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3
    const __m128 a = _mm_loadu_ps(base), b = _mm_loadu_ps(base + 4), c = _mm_loadu_ps(base + 8);
    out[0].v = _mm_shuffle_ps(a, _mm_shuffle_ps(b, c, _MM_SHUFFLE(1, 0, 3, 2)), _MM_SHUFFLE(3, 0, 3, 0));
    out[1].v = _mm_shuffle_ps(_mm_shuffle_ps(a, b, _MM_SHUFFLE(0, 0, 1, 1)), _mm_shuffle_ps(b, c, _MM_SHUFFLE(2, 2, 3, 3)),
                              _MM_SHUFFLE(2, 0, 2, 0));
    out[2].v = _mm_shuffle_ps(_mm_shuffle_ps(a, b, _MM_SHUFFLE(1, 1, 2, 2)), _mm_shuffle_ps(c, c, _MM_SHUFFLE(3, 3, 0, 0)),
                              _MM_SHUFFLE(2, 0, 2, 0));
    return;
  }
#endif
  constexpr std::uint32_t next[4] = {0, 1, 2, 3};
  load_rows<D>(base, next, out);
}

/// store_rows of the four rows from `base` on.
template <int D> VERLETPP_ALWAYS_INLINE void store_next_rows(float* base, const Lanes (&in)[D]) {
#if VERLETPP_LANES_SSE2
  if constexpr (D == 2) {
    _mm_storeu_ps(base, _mm_unpacklo_ps(in[0].v, in[1].v));
    _mm_storeu_ps(base + 4, _mm_unpackhi_ps(in[0].v, in[1].v));
    return;
  }
  if constexpr (D == 3) {
    const __m128 x = in[0].v, y = in[1].v, z = in[2].v;
    auto pick = [](__m128 low, __m128 high) VERLETPP_ALWAYS_INLINE_LAMBDA {  // low0 low2 high0 high2
      return _mm_shuffle_ps(low, high, _MM_SHUFFLE(2, 0, 2, 0));
    };
    _mm_storeu_ps(base, pick(_mm_shuffle_ps(x, y, _MM_SHUFFLE(0, 0, 0, 0)), _mm_shuffle_ps(z, x, _MM_SHUFFLE(1, 1, 0, 0))));
    _mm_storeu_ps(base + 4, pick(_mm_shuffle_ps(y, z, _MM_SHUFFLE(1, 1, 1, 1)), _mm_shuffle_ps(x, y, _MM_SHUFFLE(2, 2, 2, 2))));
    _mm_storeu_ps(base + 8, pick(_mm_shuffle_ps(z, x, _MM_SHUFFLE(3, 3, 2, 2)), _mm_shuffle_ps(y, z, _MM_SHUFFLE(3, 3, 3, 3))));
    return;
  }
#endif
  constexpr std::uint32_t next[4] = {0, 1, 2, 3};
  store_rows<D>(base, next, in);
}

/// The first eight 4-byte words of four records `stride` bytes apart: word w of record l in
/// lane l of words[w] (bits as they are, ints included).
VERLETPP_ALWAYS_INLINE void load_words(const void* first, std::size_t stride, Lanes (&words)[8]) {
  const char* base = static_cast<const char*>(first);
#if VERLETPP_LANES_SSE2
  for (int block = 0; block < 2; ++block) {
    __m128 r[4];
    for (int l = 0; l < 4; ++l) r[l] = _mm_loadu_ps(reinterpret_cast<const float*>(base + l * stride) + 4 * block);
    _MM_TRANSPOSE4_PS(r[0], r[1], r[2], r[3]);
    for (int w = 0; w < 4; ++w) words[4 * block + w].v = r[w];
  }
#else
  for (int l = 0; l < 4; ++l)
    for (int w = 0; w < 8; ++w) std::memcpy(&words[w].v[l], base + l * stride + 4 * w, 4);
#endif
}

/// load_words' inverse for words [4 * first_block, 4 * end_block): writes those words of all
/// four records, 16 bytes a record a block (the caller keeps a lane's old bits where it
/// changes nothing).
template <int FirstBlock, int EndBlock>
VERLETPP_ALWAYS_INLINE void store_words(void* first, std::size_t stride, const Lanes (&words)[8]) {
  char* base = static_cast<char*>(first);
#if VERLETPP_LANES_SSE2
  for (int block = FirstBlock; block < EndBlock; ++block) {
    __m128 r[4] = {words[4 * block].v, words[4 * block + 1].v, words[4 * block + 2].v, words[4 * block + 3].v};
    _MM_TRANSPOSE4_PS(r[0], r[1], r[2], r[3]);
    for (int l = 0; l < 4; ++l) _mm_storeu_ps(reinterpret_cast<float*>(base + l * stride) + 4 * block, r[l]);
  }
#else
  for (int l = 0; l < 4; ++l)
    for (int w = 4 * FirstBlock; w < 4 * EndBlock; ++w) std::memcpy(base + l * stride + 4 * w, &words[w].v[l], 4);
#endif
}

/// How many of a mask's four bits are set: nibble b of the constant is b's count (the
/// baseline x86-64 has no popcnt; four shifts and adds were the integration's hottest lines).
VERLETPP_ALWAYS_INLINE int count_bits(int bits) { return static_cast<int>(0x4332322132212110ull >> (4 * bits) & 0xF); }

}  // namespace verletpp
