// main() of a FRAME bench: the OpenMP wait policy the programs run with
// (core/common/thread_policy.hpp), then Google Benchmark's usual main.
#pragma once

#include "core/common/thread_policy.hpp"

#include <benchmark/benchmark.h>

#define FRAME_BENCHMARK_MAIN()                                      \
  int main(int argc, char** argv) {                                 \
    frame::ensure_passive_wait(argv);                               \
    benchmark::Initialize(&argc, argv);                             \
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1; \
    benchmark::RunSpecifiedBenchmarks();                            \
    benchmark::Shutdown();                                          \
    return 0;                                                       \
  }
