// How FRAME's OpenMP loops share the CPU with the SLAM they run next to.
//
// Wait policy: an idle OpenMP worker must sleep (OMP_WAIT_POLICY=PASSIVE), not spin. With the
// variable unset libgomp spins up to 300000 rounds (about 3 ms) at every barrier; GICP runs
// two parallel regions an iteration with serial work between them, so a worker spins through
// most of a registration, on a core the SLAM needs (and, on a loaded core, while the thread
// it waits for is not running). libgomp reads the variable once, in its own constructor,
// before main(): setenv() in main() is too late, and so is a .preinit_array entry (glibc's
// own initialisation resets the environment after it). A program therefore sets it and
// re-executes itself once: ensure_passive_wait(), first thing in main().
//
// Thread count: see default_threads().
#pragma once

namespace frame {

// Other variables a runtime reads only when a program starts, set by the same re-execution.
struct StartEnvironment {
  // GLIBC_TUNABLES=glibc.malloc.hugetlb=1 (where GLIBC_TUNABLES is unset): glibc advises its
  // heap for transparent huge pages, one page fault a 2 MB page instead of a 4 KB one. A
  // fresh `frame merge` faults its whole working set in once, and on this VM a fault costs
  // several microseconds (figures: docs/results.md, session 19). For a short-lived program
  // only: a daemon's heap lives for days, and its resident set could grow by the 2 MB
  // granularity (not measured).
  bool heap_on_huge_pages = false;
  // glibc.malloc.arena_max=1 (in the same GLIBC_TUNABLES, where it is unset): one heap for
  // every thread. glibc gives a thread that finds the main arena locked an arena of its own
  // (up to 8 a core), a separate mmap'd heap that is faulted in (4 KB pages: the huge-page
  // advice reaches the main arena's brk heap) and trimmed on its own, and the memory one
  // thread frees is not reused by the others. `frame merge` allocates on every OpenMP
  // worker and on both robots' loading threads: with one heap it faults its working set in
  // once. The cost is one lock for all threads' allocations, measured on 2 cores only
  // (docs/results.md, session 20); a short-lived program only, as above.
  bool one_heap = false;
};

// The GLIBC_TUNABLES value `env` asks for ("" when none): its settings joined by ':'.
const char* start_tunables(const StartEnvironment& env);

// When OMP_WAIT_POLICY is unset (or GLIBC_TUNABLES is, and `env` asks for tunables): sets it
// to PASSIVE (and GLIBC_TUNABLES to start_tunables(env)) and re-executes the program (/proc/self/exe, same argv); a value the user set is
// kept. Returns only when nothing had to be done or the re-execution failed (then the
// defaults stay). Call it before any thread exists.
void ensure_passive_wait(char** argv, const StartEnvironment& env = {});

// Whether idle OpenMP workers sleep (OMP_WAIT_POLICY is PASSIVE), for benches and logs.
bool passive_wait();

// Threads an OpenMP region of the merge uses when its config says 0: OpenMP's default
// (OMP_NUM_THREADS, else one a core). With passive waiting a region on a loaded core costs
// about its fair share (bench/bench_merge BM_MergeUnderLoad, a busy-loop thread on every
// core: loaded/quiet <= 2 with 1 and 2 threads alike on 2 cores), and on a quiet machine the
// cores are used. A SLAM that wants its cores to itself sets OMP_NUM_THREADS or the configs'
// `threads`.
int default_threads();

// `threads` when > 0, else default_threads().
inline int threads_or_default(int threads) { return threads > 0 ? threads : default_threads(); }

}  // namespace frame
