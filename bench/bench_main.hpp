// main() of a FRAME bench: the OpenMP wait policy and the allocator policy the programs run
// with (core/common/thread_policy.hpp, memory_policy.hpp), then Google Benchmark's usual main.
#pragma once

#include "core/common/memory_policy.hpp"
#include "core/common/thread_policy.hpp"

#include <benchmark/benchmark.h>

#define FRAME_BENCHMARK_MAIN()                                      \
  int main(int argc, char** argv) {                                 \
    frame::ensure_passive_wait(argv);                               \
    frame::retain_freed_memory();                                   \
    benchmark::Initialize(&argc, argv);                             \
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1; \
    benchmark::RunSpecifiedBenchmarks();                            \
    benchmark::Shutdown();                                          \
    return 0;                                                       \
  }
