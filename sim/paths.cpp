#include "sim/paths.hpp"

#include <algorithm>
#include <cmath>

namespace frame::sim {

namespace {
constexpr double kDeg = M_PI / 180.0;
constexpr double kStep = 0.25;  // centre-line sampling (m)
}  // namespace

double point_tunnel_distance(const SimWorld& w, int tunnel, const Eigen::Vector2d& p) {
  const Tunnel& t = w.tunnels[tunnel];
  return segment_distance_2d(p, p, t.a.head<2>(), t.b.head<2>());
}

double tunnel_tunnel_distance(const SimWorld& w, int a, int b) {
  const Tunnel &ta = w.tunnels[a], &tb = w.tunnels[b];
  return segment_distance_2d(ta.a.head<2>(), ta.b.head<2>(), tb.a.head<2>(), tb.b.head<2>());
}

Route explore_route(const SimWorld& w, int start, double length, Rng& rng, const std::function<bool(int)>& allowed,
                    const Route* prefix) {
  Route r;
  std::vector<int> visits(w.tunnels.size(), 0);
  if (prefix && !prefix->nodes.empty()) {
    r = *prefix;
    for (int t : r.tunnels) ++visits[t];
  } else {
    r.nodes.push_back(start);
  }
  int came = r.tunnels.empty() ? -1 : r.tunnels.back();
  for (int guard = 0; r.length < length && guard < 100000; ++guard) {
    const int cur = r.nodes.back();
    std::vector<int> options;
    for (int t : w.nodes[cur].tunnels)
      if (t != came && (!allowed || allowed(t))) options.push_back(t);
    if (options.empty()) {
      if (came < 0) break;  // nowhere to go at all
      options.push_back(came);  // dead end: turn back
    }
    int least = 1 << 30;
    for (int t : options) least = std::min(least, visits[t]);
    std::vector<int> best;
    for (int t : options)
      if (visits[t] == least) best.push_back(t);
    const int t = best[rng.index(static_cast<int>(best.size()))];
    const Tunnel& tt = w.tunnels[t];
    r.nodes.push_back(tt.node_a == cur ? tt.node_b : tt.node_a);
    r.tunnels.push_back(t);
    r.length += tt.length();
    ++visits[t];
    came = t;
  }
  return r;
}

CentreLine centre_line(const SimWorld& w, const Route& r) {
  std::vector<Eigen::Vector3d> raw;
  std::vector<double> wid, hei;
  for (size_t i = 0; i < r.tunnels.size(); ++i) {
    const Tunnel& t = w.tunnels[r.tunnels[i]];
    const Eigen::Vector3d a = w.nodes[r.nodes[i]].pos, b = w.nodes[r.nodes[i + 1]].pos;
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / kStep)));
    for (int k = 0; k < n; ++k) {
      raw.push_back(a + (b - a) * (static_cast<double>(k) / n));
      wid.push_back(t.width);
      hei.push_back(t.height);
    }
  }
  if (!r.nodes.empty()) {
    raw.push_back(w.nodes[r.nodes.back()].pos);
    wid.push_back(wid.empty() ? 3.0 : wid.back());
    hei.push_back(hei.empty() ? 3.0 : hei.back());
  }
  // Moving average over +-2.5 m: corners are cut, dead ends become turn-arounds.
  CentreLine line;
  const int half = 10;
  const int n = static_cast<int>(raw.size());
  line.pos.resize(n);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int cnt = 0;
    for (int j = std::max(0, i - half); j <= std::min(n - 1, i + half); ++j, ++cnt) sum += raw[j];
    line.pos[i] = sum / cnt;
  }
  line.width = wid;
  line.height = hei;
  line.s.assign(n, 0.0);
  for (int i = 1; i < n; ++i) line.s[i] = line.s[i - 1] + (line.pos[i] - line.pos[i - 1]).norm();
  return line;
}

namespace {
// Index i and fraction u with s[i] <= arc <= s[i+1].
std::pair<size_t, double> locate(const std::vector<double>& s, double arc) {
  if (s.size() < 2) return {0, 0.0};
  arc = std::clamp(arc, 0.0, s.back());
  size_t i = static_cast<size_t>(std::upper_bound(s.begin(), s.end(), arc) - s.begin());
  i = std::min(std::max<size_t>(i, 1), s.size() - 1) - 1;
  const double ds = s[i + 1] - s[i];
  return {i, ds > 0 ? (arc - s[i]) / ds : 0.0};
}
}  // namespace

Eigen::Vector3d CentreLine::at(double arc) const {
  if (pos.size() < 2) return pos.empty() ? Eigen::Vector3d::Zero() : pos[0];
  const auto [i, u] = locate(s, arc);
  return pos[i] + u * (pos[i + 1] - pos[i]);
}
double CentreLine::width_at(double arc) const {
  if (width.size() < 2) return 3.0;
  const size_t i = locate(s, arc).first;
  return std::min(width[i], width[i + 1]);
}
double CentreLine::height_at(double arc) const {
  if (height.size() < 2) return 3.0;
  const size_t i = locate(s, arc).first;
  return std::min(height[i], height[i + 1]);
}
Eigen::Vector2d CentreLine::tangent(double arc) const {
  // Over a growing window: a turn-around has a near-zero-length cusp.
  for (double h = 0.5; h < 8.0; h *= 2) {
    const Eigen::Vector2d d = (at(arc + h) - at(arc - h)).head<2>();
    if (d.norm() > 0.2 * h) return d.normalized();
  }
  const Eigen::Vector2d d = (at(arc + 8) - at(arc - 8)).head<2>();
  return d.norm() > 1e-9 ? Eigen::Vector2d(d.normalized()) : Eigen::Vector2d(1, 0);
}

namespace {
// A smooth pseudo-random signal in [-1, 1]: two sines with random wavelengths and phases.
struct Wave {
  double l1, l2, p1, p2;
  Wave(Rng& rng, double lmin, double lmax)
      : l1(rng.uniform(lmin, lmax)), l2(rng.uniform(lmin, lmax) * 0.37), p1(rng.uniform(0, 2 * M_PI)),
        p2(rng.uniform(0, 2 * M_PI)) {}
  double operator()(double s) const { return 0.7 * std::sin(2 * M_PI * s / l1 + p1) + 0.3 * std::sin(2 * M_PI * s / l2 + p2); }
};
}  // namespace

std::vector<Pose> keyframe_poses(const CentreLine& line, double s_begin, int n, double spacing, bool reverse,
                                 const PlatformMotion& m, Rng& rng) {
  const Wave lateral(rng, 25, 60), height(rng, 20, 50), roll(rng, 6, 20), pitch(rng, 6, 20), yaw(rng, 8, 25);
  const double margin = m.aerial ? 1.2 : 0.9;
  const double span = (n - 1) * spacing;
  std::vector<Pose> out;
  out.reserve(n);
  for (int k = 0; k < n; ++k) {
    const double s = reverse ? s_begin + span - k * spacing : s_begin + k * spacing;
    const Eigen::Vector3d c = line.at(s);
    const Eigen::Vector2d t = line.tangent(s);
    const Eigen::Vector2d left(-t.y(), t.x());  // of the route's direction, not of travel
    const double half = 0.5 * line.width_at(s);
    const double room = std::max(0.0, half - margin);
    const double off = std::clamp(m.lateral_offset + std::min(1.0, m.wobble * half) * lateral(s), -room, room);
    const double tunnel_h = line.height_at(s);
    double z;
    if (m.aerial) {
      z = std::clamp(2.0 + 1.0 * height(s), 0.8, std::max(0.8, std::min(3.0, tunnel_h - 1.0)));
    } else {
      z = 0.5 + 0.02 * height(3 * s);  // gait bob
    }
    const Eigen::Vector3d p(c.x() + off * left.x(), c.y() + off * left.y(), c.z() + z);
    // Heading along the direction of travel; pitch follows the grade.
    const Eigen::Vector2d dir = reverse ? Eigen::Vector2d(-t) : t;
    const double dz = line.at(s + (reverse ? -1.0 : 1.0)).z() - line.at(s + (reverse ? 1.0 : -1.0)).z();
    const double grade_pitch = -std::atan2(dz, 2.0);
    const double r = (m.aerial ? 15.0 : 1.5) * kDeg * roll(s);
    const double pch = grade_pitch + (m.aerial ? 12.0 : 1.5) * kDeg * pitch(s);
    const double y = std::atan2(dir.y(), dir.x()) + (m.aerial ? 5.0 : 2.0) * kDeg * yaw(s);
    Pose T = Pose::Identity();
    T.linear() = (Eigen::AngleAxisd(y, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pch, Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(r, Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
    T.translation() = p;
    out.push_back(T);
  }
  return out;
}

}  // namespace frame::sim
