// The order in which a frame's pair passes visit a group's pairs: batches of four that share
// no particle, which the passes solve four lanes at once (solve_contacts.cpp), then the
// pairs that fit no batch, one at a time.
//
// Why: within a group the solve is Gauss-Seidel, each pair seeing the moves of those before
// it. Four pairs with no particle in common give the same result whether solved one after
// the other or at once, so a batch keeps Gauss-Seidel while its arithmetic runs in SIMD
// lanes, and no pair of a batch waits on another's result.
#include <algorithm>
#include <cstdint>
#include <vector>

#include "contact_solver.h"
#include "parallel.h"

namespace verletpp {
namespace {

constexpr int kLanes = 4;
/// Batches being filled at once: a pair joins the oldest it shares no particle with; when
/// none has room, the oldest gives up and its pairs go to the tail.
constexpr int kOpen = 8;

/// A set of slots' bit in a 64-bit word (slot mod 64): a slot whose bit is clear is not in
/// the set, which most tests find without scanning it.
inline std::uint64_t slot_bit(std::uint32_t s) { return std::uint64_t{1} << (s & 63); }

struct OpenBatch {
  std::uint32_t pair[kLanes];  // indices into the group's original order
  std::uint32_t slot[2 * kLanes];
  std::uint64_t slot_bits = 0;  // slot_bit of each slot in `slot`
  int count = 0;
  bool holds(std::uint32_t s) const {
    if (!(slot_bits & slot_bit(s))) return false;
    for (int k = 0; k < 2 * count; ++k)
      if (slot[k] == s) return true;
    return false;
  }
};

/// Reorders full batches (4 pair indices each) so that each shares no particle with the
/// `kWindow` batches just before it, as far as the next `kLookahead` allow: a batch then
/// does not wait on the one before it (through a particle's position), and the core
/// overlaps their arithmetic. Batches move only a few places.
template <typename Pair>
void interleave_batches(const std::vector<Pair>& original, std::vector<std::uint32_t>& full,
                        std::vector<std::uint32_t>& ordered) {
  constexpr int kWindow = 2, kLookahead = 8;
  const std::size_t count = full.size() / kLanes;
  ordered.clear();
  std::uint32_t recent[kWindow][2 * kLanes];
  std::fill(&recent[0][0], &recent[0][0] + kWindow * 2 * kLanes, UINT32_MAX);
  std::uint64_t recent_bits[kWindow] = {};  // slot_bit of each batch's slots in `recent`
  int oldest = 0;
  std::uint32_t pending[kLookahead];
  int waiting = 0;
  std::size_t next = 0;
  auto is_recent = [&](std::uint32_t slot) {
    std::uint64_t any = 0;
    for (std::uint64_t bits : recent_bits) any |= bits;
    if (!(any & slot_bit(slot))) return false;
    for (int w = 0; w < kWindow; ++w)
      for (int k = 0; k < 2 * kLanes; ++k)
        if (recent[w][k] == slot) return true;
    return false;
  };
  auto independent = [&](std::uint32_t batch) {
    for (int k = 0; k < kLanes; ++k) {
      const Pair& c = original[full[kLanes * batch + k]];
      if (is_recent(c.a) || is_recent(c.b)) return false;
    }
    return true;
  };
  while (next < count || waiting > 0) {
    while (waiting < kLookahead && next < count) pending[waiting++] = static_cast<std::uint32_t>(next++);
    int pick = 0;
    while (pick < waiting && !independent(pending[pick])) ++pick;
    if (pick == waiting) pick = 0;
    const std::uint32_t batch = pending[pick];
    recent_bits[oldest] = 0;
    for (int k = 0; k < kLanes; ++k) {
      const std::uint32_t e = full[kLanes * batch + k];
      ordered.push_back(e);
      recent[oldest][2 * k] = original[e].a;
      recent[oldest][2 * k + 1] = original[e].b;
      recent_bits[oldest] |= slot_bit(original[e].a) | slot_bit(original[e].b);
    }
    oldest = (oldest + 1) % kWindow;
    std::copy(pending + pick + 1, pending + waiting, pending + pick);
    --waiting;
  }
}

/// Reorders pairs[begin, end) into full batches first, then the rest; returns where the
/// batches end. A function of the pairs alone (deterministic). Pairs move only a few places,
/// so the group keeps its cell order (a pile is solved bottom up, as it is supported).
template <typename Pair>
std::uint32_t batch_group(std::vector<Pair>& pairs, std::uint32_t begin, std::uint32_t end,
                          std::vector<Pair>& original, std::vector<std::uint32_t>& full,
                          std::vector<std::uint32_t>& tail, std::vector<std::uint32_t>& ordered) {
  original.assign(pairs.begin() + begin, pairs.begin() + end);
  full.clear();
  tail.clear();
  OpenBatch open[kOpen];
  int open_count = 0;
  auto close = [&](int i) {  // drops open[i], keeping the others' order
    std::copy(open + i + 1, open + open_count, open + i);
    --open_count;
  };
  for (std::uint32_t e = 0; e < original.size(); ++e) {
    // A pair that carries nothing is mostly apart and stays so: one at a time, the passes
    // skip it after a look at its gap, where a batch would load all it holds.
    if (original[e].normal_impulse == 0.0f) {
      tail.push_back(e);
      continue;
    }
    const std::uint32_t a = original[e].a, b = original[e].b;
    int i = 0;
    while (i < open_count && (open[i].holds(a) || open[i].holds(b))) ++i;
    if (i == open_count) {
      if (open_count == kOpen) {
        tail.insert(tail.end(), open[0].pair, open[0].pair + open[0].count);
        close(0);
        --i;
      }
      open[i].count = 0;
      open[i].slot_bits = 0;
      ++open_count;
    }
    OpenBatch& batch = open[i];
    batch.pair[batch.count] = e;
    batch.slot[2 * batch.count] = a;
    batch.slot[2 * batch.count + 1] = b;
    batch.slot_bits |= slot_bit(a) | slot_bit(b);
    if (++batch.count == kLanes) {
      full.insert(full.end(), batch.pair, batch.pair + kLanes);
      close(i);
    }
  }
  for (int i = 0; i < open_count; ++i) tail.insert(tail.end(), open[i].pair, open[i].pair + open[i].count);
  interleave_batches(original, full, ordered);
  std::uint32_t written = begin;
  for (std::uint32_t e : ordered) pairs[written++] = original[e];
  const std::uint32_t batched = written;
  for (std::uint32_t e : tail) pairs[written++] = original[e];
  return batched;
}

/// A thread's scratch for batch_group, reached through a call: the library's thread_locals
/// go through __tls_get_addr, which GCC called again at each use once batch_group was
/// inlined (twice a pair); a reference from a call is one register.
template <typename Pair> struct BatchScratch {
  std::vector<Pair> original;
  std::vector<std::uint32_t> full, tail, ordered;
};
template <typename Pair> [[gnu::noinline]] BatchScratch<Pair>& batch_scratch() {
  thread_local BatchScratch<Pair> scratch;
  return scratch;
}

}  // namespace

template <int D> void form_batches(ContactList<D>& list, int threads) {
  const std::size_t groups = list.group_begin.size() - 1;
  if (list.group_batched_end.size() != groups) {
    list.group_batched_end.assign(groups, ContactList<D>::kUnbatched);
    list.group_batched_for.assign(groups, 0);
  }
  const int nt = list.pairs.size() < min_parallel_items(Work::Light) ? 1 : threads;
  parallel_for(static_cast<std::int64_t>(groups), nt, [&](std::int64_t g) {
    const std::uint32_t end = list.awake_end(g);
    // None of the pairs batched was taken out, and none came in: the order is as batched.
    if (list.group_batched_end[g] != ContactList<D>::kUnbatched && list.group_batched_for[g] == end) return;
    BatchScratch<PairContact<D>>& scratch = batch_scratch<PairContact<D>>();
    list.group_batched_end[g] =
        batch_group(list.pairs, list.group_begin[g], end, scratch.original, scratch.full, scratch.tail, scratch.ordered);
    list.group_batched_for[g] = end;
  }, /*min_items=*/2);
}

template void form_batches<2>(ContactList<2>&, int);
template void form_batches<3>(ContactList<3>&, int);

}  // namespace verletpp
