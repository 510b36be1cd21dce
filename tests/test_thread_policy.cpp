// The start environment `frame` re-executes itself with (core/common/thread_policy.hpp):
// the GLIBC_TUNABLES value it asks for, and that glibc takes every setting of that value.
// (The variable a running frame has is tests/omp_passive.sh's: glibc rewrites it there to
// its first setting once parsed, so the second one is checked here, through the loader.)
#include "core/common/thread_policy.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <string>

namespace {

// The dynamic loader's own report of the tunables it parsed from `tunables`.
std::string loader_tunables(const std::string& tunables) {
  const char* loader = "/lib64/ld-linux-x86-64.so.2";
  if (::access(loader, X_OK) != 0) return {};
  const std::string cmd = "GLIBC_TUNABLES='" + tunables + "' " + loader + " --list-tunables 2>/dev/null";
  std::string out;
  if (FILE* p = ::popen(cmd.c_str(), "r")) {
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    ::pclose(p);
  }
  return out;
}

}  // namespace

TEST(StartTunables, OneHeapOnHugePagesJoinsBothSettings) {
  frame::StartEnvironment env;
  EXPECT_STREQ(frame::start_tunables(env), "");
  env.heap_on_huge_pages = true;
  EXPECT_STREQ(frame::start_tunables(env), "glibc.malloc.hugetlb=1");
  env.one_heap = true;
  EXPECT_STREQ(frame::start_tunables(env), "glibc.malloc.hugetlb=1:glibc.malloc.arena_max=1");
  env.heap_on_huge_pages = false;
  EXPECT_STREQ(frame::start_tunables(env), "glibc.malloc.arena_max=1");
}

TEST(StartTunables, GlibcTakesEverySetting) {
  frame::StartEnvironment env;
  env.heap_on_huge_pages = true;
  env.one_heap = true;
  const std::string out = loader_tunables(frame::start_tunables(env));
  if (out.empty()) GTEST_SKIP() << "no x86-64 glibc loader with --list-tunables";
  EXPECT_NE(out.find("glibc.malloc.hugetlb: 0x1 "), std::string::npos) << out;
  EXPECT_NE(out.find("glibc.malloc.arena_max: 0x1 "), std::string::npos) << out;
}
