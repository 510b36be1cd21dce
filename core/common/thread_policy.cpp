#include "core/common/thread_policy.hpp"

#include <omp.h>
#include <strings.h>
#include <unistd.h>

#include <cstdlib>

namespace frame {

void ensure_passive_wait(char** argv, const StartEnvironment& env) {
  const bool huge_heap = env.heap_on_huge_pages && !std::getenv("GLIBC_TUNABLES");
  if (std::getenv("OMP_WAIT_POLICY") && !huge_heap) return;
  ::setenv("OMP_WAIT_POLICY", "PASSIVE", 0);
  if (huge_heap) ::setenv("GLIBC_TUNABLES", "glibc.malloc.hugetlb=1", 0);
  ::execv("/proc/self/exe", argv);
  // execv failed (no /proc): carry on with the default policy.
}

bool passive_wait() {
  const char* p = std::getenv("OMP_WAIT_POLICY");
  return p && ::strcasecmp(p, "passive") == 0;
}

int default_threads() { return omp_get_max_threads(); }

}  // namespace frame
