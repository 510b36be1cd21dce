// When a place index over a growing map is rebuilt: often while it is cheap, and never for
// more than a set share of a core.
#pragma once

#include <algorithm>
#include <cstddef>

namespace frame {

// A daemon scores its unmerged peers against its own map, which grows a keyframe at a
// time; the PlaceIndex over it is rebuilt, not extended (a build is linear in the map:
// ~1.7 us a keyframe, bench_scale). Rebuilding on every change would cost the build each
// period: at 100k keyframes a build every 0.2 s is most of a core. The rule: a changed map
// is rebuilt once `min_period_s` has passed and the time since the last build is at least
// that build's duration over `max_core_share`, so the rebuilds take at most that share of
// one core whatever the map size, and a small map (a build of a few ms) is still rebuilt
// every `min_period_s`.
struct IndexRefreshPolicy {
  double min_period_s = 0.2;    // the fastest refresh: the heartbeat's scoring cadence
  double max_core_share = 0.02; // share of one core the rebuilds may take (the SLAM needs the rest)
};

class IndexRefresh {
 public:
  explicit IndexRefresh(const IndexRefreshPolicy& policy = {}) : policy_(policy) {}

  // Whether an index built over `keyframes` should replace the one built last.
  bool due(double now, size_t keyframes) const {
    if (!built_) return keyframes > 0;
    if (keyframes == keyframes_) return false;
    const double wait = std::max(policy_.min_period_s, last_build_s_ / policy_.max_core_share);
    return now - last_time_ >= wait;
  }
  // An index over `keyframes` was built at `now`, taking `build_s`.
  void built(double now, size_t keyframes, double build_s) {
    built_ = true, last_time_ = now, keyframes_ = keyframes, last_build_s_ = build_s;
    ++builds_, total_build_s_ += build_s;
  }

  size_t keyframes() const { return keyframes_; }
  size_t builds() const { return builds_; }
  double total_build_s() const { return total_build_s_; }

 private:
  IndexRefreshPolicy policy_;
  bool built_ = false;
  double last_time_ = 0, last_build_s_ = 0, total_build_s_ = 0;
  size_t keyframes_ = 0, builds_ = 0;
};

}  // namespace frame
