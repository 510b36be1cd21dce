# Sourced by the shell tests that use DDS on loopback: claim_domain VAR sets VAR to a domain
# that no other live test process holds, by the lock files of tests/test_domain.hpp (an
# flock on $TMPDIR/frame-test-domains/<d>, held while this shell and its children live).
# ctest runs tests side by side, and two on one domain see each other's robots.
claim_domain() {
  local dir="${TMPDIR:-/tmp}/frame-test-domains" start i d fd
  mkdir -p "$dir" || { echo "claim_domain: cannot create $dir" >&2; return 1; }
  start=$(( ($$ * 7 + RANDOM) % 230 ))
  for ((i = 0; i < 230; i++)); do
    d=$(( 1 + (start + i) % 230 ))   # 1..230, as test_domain.hpp
    exec {fd}<>"$dir/$d" || continue
    if flock -n "$fd"; then
      printf -v "$1" '%d' "$d"
      return 0
    fi
    exec {fd}>&-
  done
  echo "claim_domain: every test domain is held by another process" >&2
  return 1
}
