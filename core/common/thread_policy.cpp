#include "core/common/thread_policy.hpp"

#include <omp.h>
#include <strings.h>
#include <unistd.h>

#include <cstdlib>

namespace frame {

const char* start_tunables(const StartEnvironment& env) {
  if (env.heap_on_huge_pages && env.one_heap) return "glibc.malloc.hugetlb=1:glibc.malloc.arena_max=1";
  if (env.heap_on_huge_pages) return "glibc.malloc.hugetlb=1";
  if (env.one_heap) return "glibc.malloc.arena_max=1";
  return "";
}

void ensure_passive_wait(char** argv, const StartEnvironment& env) {
  const char* tunables = start_tunables(env);
  const bool set_tunables = *tunables != '\0' && !std::getenv("GLIBC_TUNABLES");
  if (std::getenv("OMP_WAIT_POLICY") && !set_tunables) return;
  ::setenv("OMP_WAIT_POLICY", "PASSIVE", 0);
  if (set_tunables) ::setenv("GLIBC_TUNABLES", tunables, 0);
  ::execv("/proc/self/exe", argv);
  // execv failed (no /proc): carry on with the default policy.
}

bool passive_wait() {
  const char* p = std::getenv("OMP_WAIT_POLICY");
  return p && ::strcasecmp(p, "passive") == 0;
}

int default_threads() { return omp_get_max_threads(); }

}  // namespace frame
