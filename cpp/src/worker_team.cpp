// The worker threads that every parallel loop of the engine shares (see parallel.h).
//
// Why not OpenMP regions: a region ends at a barrier, so the caller waits for every thread
// of the team to wake, even one that arrives after the work is gone; with passive waits a
// wake-up costs 50-60 us, and a frame enters a hundred regions. Here the caller takes
// chunks itself from the moment it publishes a job and waits only for the chunks that
// others took, so a late or busy worker costs nothing but its own chunk.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>

#include <pthread.h>

#include "parallel.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define VERLETPP_CPU_RELAX() _mm_pause()
#else
#define VERLETPP_CPU_RELAX() std::this_thread::yield()
#endif

namespace verletpp {
namespace {

using Clock = std::chrono::steady_clock;

// How long an idle worker keeps looking for the next job before it sleeps. The stages of a
// substep follow each other within microseconds, so a worker that waits this long sees the
// whole step awake; after the step it sleeps. Passive waits (OMP_WAIT_POLICY=passive, the
// user's wish to spare the cores) shorten it tenfold.
std::chrono::microseconds idle_spin() {
  return std::chrono::microseconds(passive_waits() ? 200 : 2000);
}

/// A job's chunks are split in one contiguous block per thread taking part, as a static
/// schedule would (each thread works on the same part of the arrays in every stage, so its
/// caches keep them); a thread that finishes its block takes chunks from the others'.
/// Each block is one 64-bit word on a cache line of its own: the job's number (high 32
/// bits), the block's end (16 bits) and its next unclaimed chunk (low 16 bits). A thread
/// that read an older number claims nothing, so it never runs a chunk of a job it did not
/// see start.
class WorkerTeam {
 public:
  WorkerTeam() : blocks_(new Block[hardware_threads()]) {}

  /// Runs call(context, c) for every c in [0, chunks) on this thread and up to helpers others.
  void run(int helpers, std::int64_t chunks, ChunkCall call, void* context) {
    start_workers(helpers);
    job_call_ = call;
    job_context_ = context;
    done_.store(0, std::memory_order_relaxed);
    const int team = helpers + 1;
    const std::uint32_t job = ++job_number_;
    for (int p = 0; p < team; ++p) {
      const std::uint64_t begin = chunks * p / team, end = chunks * (p + 1) / team;
      blocks_[p].word.store((std::uint64_t{job} << 32) | (end << 16) | begin, std::memory_order_release);
    }
    team_.store(team, std::memory_order_relaxed);
    job_.store(job, std::memory_order_seq_cst);
    if (sleepers_.load(std::memory_order_seq_cst) > 0) {
      { std::lock_guard<std::mutex> lock(mutex_); }
      wake_.notify_all();
    }
    const Clock::time_point start = Clock::now();
    std::int64_t chunk = 0, mine = 0;
    std::exception_ptr error;
    while (claim(job, 0, team, chunk)) {
      // After a throw the caller's chunks are claimed and skipped; the others' are waited
      // for, since they use the caller's frame.
      if (!error) try {
        call(context, chunk);
      } catch (...) {
        error = std::current_exception();
      }
      ++mine;
    }
    // Only chunks that another thread took are left: wait for them.
    const Clock::time_point own = Clock::now();
    std::int64_t done = mine + done_.load(std::memory_order_acquire);
    for (int spins = 0; done < chunks; ++spins) {
      if (spins < 4096) VERLETPP_CPU_RELAX(); else std::this_thread::yield();
      done = mine + done_.load(std::memory_order_acquire);
    }
    judge(own - start, Clock::now() - own);
    if (error) std::rethrow_exception(error);
  }

  /// False while the caller should run jobs alone (see judge).
  bool helps() {
    if (solo_jobs_ == 0) return true;
    --solo_jobs_;
    return false;
  }

 private:
  /// A worker that shares its core with another program is paused in the middle of its
  /// chunks, and the caller waits for them: when it waited longer than it worked, the next
  /// jobs run on the caller alone, twice as many each time it happens again (up to a few
  /// seconds of frames), so that a busy machine stops paying for the pauses.
  void judge(Clock::duration worked, Clock::duration waited) {
    if (waited <= worked) {
      solo_backoff_ = 1;
      return;
    }
    solo_jobs_ = solo_backoff_;
    solo_backoff_ = std::min<std::int64_t>(2 * solo_backoff_, 1 << 14);
  }

  struct alignas(64) Block {
    std::atomic<std::uint64_t> word{0};
  };

  /// The next chunk of job `job` for thread `self`: from its own block, else from another's.
  bool claim(std::uint32_t job, int self, int team, std::int64_t& chunk) {
    for (int k = 0; k < team; ++k) {
      std::atomic<std::uint64_t>& word = blocks_[(self + k) % team].word;
      std::uint64_t s = word.load(std::memory_order_acquire);
      for (;;) {
        const std::uint32_t next = s & 0xffff, end = (s >> 16) & 0xffff;
        if (static_cast<std::uint32_t>(s >> 32) != job || next >= end) break;
        if (word.compare_exchange_weak(s, s + 1, std::memory_order_acq_rel, std::memory_order_acquire)) {
          chunk = next;
          return true;
        }
      }
    }
    return false;
  }

  void start_workers(int helpers) {
    while (workers_ < helpers) {
      const int index = workers_;
      try {
        std::thread([this, index] { work(index + 1); }).detach();
      } catch (const std::system_error&) {
        return;  // no more threads: the caller and the started ones do the work
      }
      ++workers_;
    }
  }

  void work(int self) {
    std::uint32_t seen = job_.load(std::memory_order_acquire);
    for (;;) {
      seen = wait_for_job(seen);
      const int team = team_.load(std::memory_order_relaxed);
      if (self >= team) continue;
      std::int64_t chunk = 0;
      while (claim(seen, self, team, chunk)) {
        // The job's fields were written before its number: claiming a chunk (acquire)
        // makes them visible, and they stay until the caller has every chunk back.
        job_call_(job_context_, chunk);
        done_.fetch_add(1, std::memory_order_release);
      }
    }
  }

  std::uint32_t wait_for_job(std::uint32_t seen) {
    const Clock::time_point until = Clock::now() + idle_spin();
    for (int spins = 1;; ++spins) {
      const std::uint32_t job = job_.load(std::memory_order_acquire);
      if (job != seen) return job;
      VERLETPP_CPU_RELAX();
      if (spins % 256 != 0) continue;
      if (Clock::now() > until) break;
      std::this_thread::yield();  // a program waiting for this core gets it

    }
    std::unique_lock<std::mutex> lock(mutex_);
    sleepers_.fetch_add(1, std::memory_order_seq_cst);
    std::uint32_t job = seen;
    wake_.wait(lock, [&] { return (job = job_.load(std::memory_order_seq_cst)) != seen; });
    sleepers_.fetch_sub(1, std::memory_order_relaxed);
    return job;
  }

  std::unique_ptr<Block[]> blocks_;
  alignas(64) std::atomic<std::uint32_t> job_{0};   // the newest job's number
  std::atomic<int> team_{0};                        // threads [0, team) take part in it
  alignas(64) std::atomic<std::int64_t> done_{0};   // chunks the workers finished of it
  alignas(64) std::atomic<int> sleepers_{0};
  std::mutex mutex_;
  std::condition_variable wake_;
  ChunkCall job_call_ = nullptr;
  void* job_context_ = nullptr;
  std::uint32_t job_number_ = 0;
  int workers_ = 0;
  std::int64_t solo_jobs_ = 0, solo_backoff_ = 1;
};

// One team for the process. A forked child has none of its threads: it forgets the team
// (pthread_atfork) and makes its own. Its threads run until the process ends, so it is never
// destroyed. team_busy admits one job at a time, and with it one thread here at a time.
std::atomic<WorkerTeam*> team{nullptr};
std::atomic<bool> team_busy{false};

void forget_team_in_child() {
  team.store(nullptr, std::memory_order_relaxed);
  team_busy.store(false, std::memory_order_relaxed);
}

}  // namespace

int hardware_threads() {
  static const int count = std::max(1u, std::thread::hardware_concurrency());
  return count;
}

bool run_chunks(int threads, std::int64_t chunks, ChunkCall call, void* context) {
  const int helpers = std::min<std::int64_t>({threads, hardware_threads(), chunks}) - 1;
  if (helpers < 1 || chunks > kMaxChunks) return false;
  // One job at a time: another world stepping on another thread, or a loop inside a
  // chunk, runs inline (results never depend on it).
  bool idle = false;
  if (!team_busy.compare_exchange_strong(idle, true, std::memory_order_acquire)) return false;
  struct Release {
    ~Release() { team_busy.store(false, std::memory_order_release); }
  } release;
  WorkerTeam* workers = team.load(std::memory_order_relaxed);
  if (workers == nullptr) {
    static const int registered = pthread_atfork(nullptr, nullptr, forget_team_in_child);
    (void)registered;
    workers = new WorkerTeam();
    team.store(workers, std::memory_order_relaxed);
  }
  if (!workers->helps()) return false;
  workers->run(helpers, chunks, call, context);
  return true;
}

}  // namespace verletpp
