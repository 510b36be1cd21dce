#include "sim/world.hpp"

#include "sim/rng.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace frame::sim {

WorldType parse_world_type(const std::string& name) {
  if (name == "mine" || name == "tunnels") return WorldType::Mine;
  if (name == "corridors") return WorldType::Corridors;
  throw std::invalid_argument("unknown world '" + name + "' (expected mine or corridors)");
}

std::string world_type_name(WorldType t) { return t == WorldType::Mine ? "mine" : "corridors"; }

double SimWorld::total_length_m() const {
  double sum = 0;
  for (const auto& t : tunnels) sum += t.length();
  return sum;
}

double segment_distance_2d(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1, const Eigen::Vector2d& q0,
                           const Eigen::Vector2d& q1) {
  auto point_seg = [](const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    const Eigen::Vector2d ab = b - a;
    const double l2 = ab.squaredNorm();
    const double t = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
    return (p - (a + t * ab)).norm();
  };
  auto cross = [](const Eigen::Vector2d& u, const Eigen::Vector2d& v) { return u.x() * v.y() - u.y() * v.x(); };
  const Eigen::Vector2d r = p1 - p0, s = q1 - q0;
  const double den = cross(r, s);
  if (std::abs(den) > 1e-12) {
    const double t = cross(q0 - p0, s) / den, u = cross(q0 - p0, r) / den;
    if (t >= 0 && t <= 1 && u >= 0 && u <= 1) return 0.0;  // they cross
  }
  return std::min({point_seg(p0, q0, q1), point_seg(p1, q0, q1), point_seg(q0, p0, p1), point_seg(q1, p0, p1)});
}

// ---------------------------------------------------------------------------------------
// Wall noise: value noise on an integer lattice, hashed (no tables, any world size).

namespace {

inline float lattice(uint32_t seed, int x, int y, int z) {
  uint32_t h = seed ^ (static_cast<uint32_t>(x) * 0x8da6b343u) ^ (static_cast<uint32_t>(y) * 0xd8163841u) ^
               (static_cast<uint32_t>(z) * 0xcb1ab31fu);
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return static_cast<float>(h) * (2.0f / 4294967295.0f) - 1.0f;
}

inline double smooth01(double t) { return t * t * (3.0 - 2.0 * t); }

double value_noise(uint32_t seed, double x, double y, double z) {
  const double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  const int ix = static_cast<int>(fx), iy = static_cast<int>(fy), iz = static_cast<int>(fz);
  const double tx = smooth01(x - fx), ty = smooth01(y - fy), tz = smooth01(z - fz);
  auto lerp = [](double a, double b, double t) { return a + (b - a) * t; };
  const double c00 = lerp(lattice(seed, ix, iy, iz), lattice(seed, ix + 1, iy, iz), tx);
  const double c10 = lerp(lattice(seed, ix, iy + 1, iz), lattice(seed, ix + 1, iy + 1, iz), tx);
  const double c01 = lerp(lattice(seed, ix, iy, iz + 1), lattice(seed, ix + 1, iy, iz + 1), tx);
  const double c11 = lerp(lattice(seed, ix, iy + 1, iz + 1), lattice(seed, ix + 1, iy + 1, iz + 1), tx);
  return lerp(lerp(c00, c10, ty), lerp(c01, c11, ty), tz);
}

// Clearance inside one stretch; also returns the height above its floor.
inline double tunnel_clearance(const Tunnel& t, const Eigen::Vector3d& p, double* above_floor) {
  const double px = p.x() - t.a.x(), py = p.y() - t.a.y();
  const double s = std::clamp(px * t.dir2.x() + py * t.dir2.y(), 0.0, t.len2d);
  const double dx = px - s * t.dir2.x(), dy = py - s * t.dir2.y();
  const double d = std::sqrt(dx * dx + dy * dy);
  const double u = t.len2d > 0 ? s / t.len2d : 0.0;
  const double v = p.z() - (t.a.z() + u * (t.b.z() - t.a.z()));
  *above_floor = v;
  const double r = 0.5 * t.width;
  double e;
  if (t.arched) {
    // D profile: vertical walls up to c, then an elliptic roof. k * (1 - |(d/r, vv/bh)|)
    // has a gradient of at most 1, so it never overestimates the distance to the wall.
    const double c = std::max(t.height - r, 0.55 * t.height);
    const double bh = t.height - c;
    const double vv = std::max(v - c, 0.0);
    e = std::min(r, bh) * (1.0 - std::sqrt((d / r) * (d / r) + (vv / bh) * (vv / bh)));
  } else {
    e = std::min(r - d, t.height - v);
  }
  return std::min(v, e);
}

}  // namespace

Clearance smooth_clearance(const SimWorld& w, const Eigen::Vector3d& p) {
  Clearance out;
  const int ix = static_cast<int>(std::floor((p.x() - w.grid_min.x()) / w.cell_m));
  const int iy = static_cast<int>(std::floor((p.y() - w.grid_min.y()) / w.cell_m));
  if (ix < 0 || iy < 0 || ix >= w.grid_nx || iy >= w.grid_ny) return out;
  const int cell = iy * w.grid_nx + ix;
  for (int k = w.cell_begin[cell]; k < w.cell_begin[cell + 1]; ++k) {
    const int ti = w.cell_items[k];
    double v;
    const double g = tunnel_clearance(w.tunnels[ti], p, &v);
    if (g > out.f) {
      out.f = g;
      out.above_floor = v;
      out.tunnel = ti;
    }
  }
  return out;
}

double wall_noise(const SimWorld& w, const Eigen::Vector3d& p, double above_floor) {
  double n = 0;
  uint32_t seed = static_cast<uint32_t>(w.noise_seed);
  for (const auto& o : w.noise) {
    const double inv = 1.0 / o.scale;
    n += o.amplitude * value_noise(seed, p.x() * inv, p.y() * inv, p.z() * inv);
    seed = seed * 0x9E3779B1u + 0x7F4A7C15u;
  }
  // Floors are graded: a third of the wall roughness in the middle of the floor.
  const double floor_weight = 0.35 + 0.65 * std::clamp(above_floor / 1.2, 0.0, 1.0);
  return n * floor_weight;
}

double clearance(const SimWorld& w, const Eigen::Vector3d& p) {
  const Clearance c = smooth_clearance(w, p);
  if (c.tunnel < 0) return c.f;
  return c.f - wall_noise(w, p, c.above_floor);
}

double albedo(const SimWorld& w, const Eigen::Vector3d& p) {
  const uint32_t seed = static_cast<uint32_t>(w.noise_seed ^ 0xA5A5A5A5u);
  const double n = value_noise(seed, p.x() * 0.7, p.y() * 0.7, p.z() * 0.7);
  return std::clamp(0.45 + 0.35 * n, 0.0, 1.0);
}

namespace {

constexpr double kInf = 1e18;

// Time for x0 + t*dx to reach |x| = lim from inside.
inline double slab_exit(double x0, double dx, double lim) {
  if (dx > 1e-12) return (lim - x0) / dx;
  if (dx < -1e-12) return (-lim - x0) / dx;
  return kInf;
}

// How far the ray can go from p while staying where this stretch's smooth clearance
// exceeds the wall noise (`inset`; `floor_inset` for the floor, which is smoother), i.e.
// certainly in free space. Exact in the straight part; in the rounded end caps the
// clearance itself (a distance bound) is used. 0 when p is not in that core.
double core_exit(const Tunnel& t, const Eigen::Vector3d& p, const Eigen::Vector3d& d, double inset, double floor_inset) {
  const double px = p.x() - t.a.x(), py = p.y() - t.a.y();
  const double s0 = px * t.dir2.x() + py * t.dir2.y();
  const double l0 = -px * t.dir2.y() + py * t.dir2.x();
  const double slope = t.len2d > 0 ? (t.b.z() - t.a.z()) / t.len2d : 0.0;
  const double v0 = p.z() - (t.a.z() + slope * std::clamp(s0, 0.0, t.len2d));
  const double r = 0.5 * t.width;
  if (s0 < 0 || s0 > t.len2d) {
    double v;
    const double g = tunnel_clearance(t, p, &v);
    return std::max(0.0, g - inset);
  }
  const double ds = d.x() * t.dir2.x() + d.y() * t.dir2.y();
  const double dl = -d.x() * t.dir2.y() + d.y() * t.dir2.x();
  const double dv = d.z() - slope * ds;
  if (v0 <= floor_inset) return 0.0;
  double exit = ds > 1e-12 ? (t.len2d - s0) / ds : ds < -1e-12 ? -s0 / ds : kInf;
  if (dv < -1e-12) exit = std::min(exit, (v0 - floor_inset) / -dv);
  if (!t.arched) {
    const double R = r - inset;
    if (std::abs(l0) >= R || v0 >= t.height - inset) return 0.0;
    exit = std::min(exit, slab_exit(l0, dl, R));
    if (dv > 1e-12) exit = std::min(exit, (t.height - inset - v0) / dv);
    return std::max(0.0, exit);
  }
  const double c = std::max(t.height - r, 0.55 * t.height);
  const double bh = t.height - c;
  const double sigma = 1.0 - inset / std::min(r, bh);
  if (sigma <= 0) return 0.0;
  const double R = sigma * r, B = sigma * bh;
  const double w0 = v0 - c;
  if (std::abs(l0) >= R) return 0.0;
  if (w0 > 0 && (l0 / R) * (l0 / R) + (w0 / B) * (w0 / B) >= 1.0) return 0.0;
  exit = std::min(exit, slab_exit(l0, dl, R));
  // Roof: the larger root of the scaled ellipse, when it is above the springline.
  const double qa = (dl / R) * (dl / R) + (dv / B) * (dv / B);
  if (qa > 1e-18) {
    const double qb = 2.0 * (l0 * dl / (R * R) + w0 * dv / (B * B));
    const double qc = (l0 / R) * (l0 / R) + (w0 / B) * (w0 / B) - 1.0;
    const double disc = qb * qb - 4 * qa * qc;
    if (disc >= 0) {
      const double te = (-qb + std::sqrt(disc)) / (2 * qa);
      if (te >= 0 && w0 + te * dv >= 0) exit = std::min(exit, te);
    }
  }
  return std::max(0.0, exit);
}

}  // namespace

double raycast(const SimWorld& w, const Eigen::Vector3d& o, const Eigen::Vector3d& dir, double max_range) {
  const double A = w.noise_bound + 0.01;
  // Floor noise is at most A*(0.35 + 0.65 v/1.2) (see wall_noise): below that height only.
  const double A_floor = 0.35 * A / std::max(0.2, 1.0 - 0.65 * A / 1.2) + 0.02;
  const double step_div = 1.0 + w.noise_lipschitz;
  double t = 0.0, t_free = 0.0, f_free = 1e9, f_hit = -1e9;
  bool hit = false;
  for (int iter = 0; iter < 20000 && t <= max_range; ++iter) {
    const Eigen::Vector3d p = o + t * dir;
    const int ix = static_cast<int>(std::floor((p.x() - w.grid_min.x()) / w.cell_m));
    const int iy = static_cast<int>(std::floor((p.y() - w.grid_min.y()) / w.cell_m));
    if (ix < 0 || iy < 0 || ix >= w.grid_nx || iy >= w.grid_ny) {
      if (iter == 0) return -1.0;
      hit = true;
      break;
    }
    // Free core of any stretch: jump to where it ends.
    const int cell = iy * w.grid_nx + ix;
    double jump = 0.0, best = -1e9, above = 0.0;
    bool any = false;
    for (int k = w.cell_begin[cell]; k < w.cell_begin[cell + 1]; ++k) {
      const Tunnel& tn = w.tunnels[w.cell_items[k]];
      double v;
      const double g = tunnel_clearance(tn, p, &v);
      if (g > best) best = g, above = v, any = true;
      if (g > A_floor) jump = std::max(jump, core_exit(tn, p, dir, A, A_floor));
    }
    if (!any) {
      if (iter == 0) return -1.0;
      hit = true;
      break;
    }
    if (jump > 0.02) {
      t_free = t;
      f_free = 1e9;
      t += jump + 1e-4;
      continue;
    }
    // Near the rough wall: sphere-trace the noisy clearance, never slower than a small
    // range-dependent step (the wall detail is coarser than that at long range).
    const double fn = best - wall_noise(w, p, above);
    if (fn < 0.0) {
      if (iter == 0) return -1.0;
      f_hit = fn;
      hit = true;
      break;
    }
    if (fn < 0.004) return t <= max_range ? t : -1.0;
    // The rough wall is smooth at the step's scale: when the clearance has been falling,
    // aim at the secant's root (an overshoot is caught and refined below).
    double step = std::max(fn / step_div, 0.03 + 0.003 * t);
    if (f_free < 1e8 && f_free > fn) step = std::max(step, 0.8 * fn * (t - t_free) / (f_free - fn));
    t_free = t;
    f_free = fn;
    t += step;
  }
  if (!hit) return -1.0;
  // Regula falsi (Illinois) between the last free point and the first point in rock:
  // the clearance is nearly linear over a step, so two or three evaluations suffice.
  double lo = t_free, hi = t, flo = f_free, fhi = f_hit;
  if (!(flo > 0 && fhi < 0 && flo < 1e8 && fhi > -1e8)) {
    flo = clearance(w, o + lo * dir);
    fhi = clearance(w, o + hi * dir);
  }
  double r = 0.5 * (lo + hi);
  for (int i = 0; i < 8 && flo > 0 && fhi < 0 && fhi > -1e8; ++i) {
    r = lo + (hi - lo) * flo / (flo - fhi);
    const double fr = clearance(w, o + r * dir);
    if (std::abs(fr) < 0.003 || hi - lo < 0.004) break;
    if (fr > 0) lo = r, flo = fr, fhi *= 0.5;
    else hi = r, fhi = fr, flo *= 0.5;
  }
  if (!(fhi > -1e8)) {
    // The far point left every stretch: bisect on the sign only.
    for (int i = 0; i < 14; ++i) {
      const double mid = 0.5 * (lo + hi);
      if (clearance(w, o + mid * dir) > 0) lo = mid;
      else hi = mid;
    }
    r = 0.5 * (lo + hi);
  }
  return r <= max_range ? r : -1.0;
}

// ---------------------------------------------------------------------------------------
// Generators.

namespace {

constexpr double kDeg = M_PI / 180.0;

struct Builder {
  SimWorld& w;
  Rng rng;
  double pillar;  // minimum rock between unrelated tunnels

  int add_node(const Eigen::Vector3d& pos) {
    w.nodes.push_back({pos, {}});
    return static_cast<int>(w.nodes.size()) - 1;
  }

  int add_tunnel(int na, int nb, double width, double height, bool arched, bool chamber) {
    Tunnel t;
    t.node_a = na;
    t.node_b = nb;
    t.a = w.nodes[na].pos;
    t.b = w.nodes[nb].pos;
    t.width = width;
    t.height = height;
    t.arched = arched;
    t.chamber = chamber;
    const Eigen::Vector2d d = (t.b - t.a).head<2>();
    t.len2d = d.norm();
    t.dir2 = t.len2d > 0 ? Eigen::Vector2d(d / t.len2d) : Eigen::Vector2d(1, 0);
    w.tunnels.push_back(t);
    const int id = static_cast<int>(w.tunnels.size()) - 1;
    w.nodes[na].tunnels.push_back(id);
    w.nodes[nb].tunnels.push_back(id);
    return id;
  }

  // A new stretch from node `from` to `end` keeps `pillar` metres of rock to every stretch
  // not meeting at `from`, and leaves the junction at a clear angle from its neighbours.
  bool can_place(int from, const Eigen::Vector3d& end, double width) const {
    const Eigen::Vector2d a = w.nodes[from].pos.head<2>(), b = end.head<2>();
    const Eigen::Vector2d dir = (b - a).normalized();
    for (int ti : w.nodes[from].tunnels) {
      const Tunnel& t = w.tunnels[ti];
      const Eigen::Vector2d other = (t.node_a == from ? t.b - t.a : t.a - t.b).head<2>().normalized();
      if (dir.dot(other) > std::cos(40 * kDeg)) return false;
    }
    for (size_t i = 0; i < w.tunnels.size(); ++i) {
      const Tunnel& t = w.tunnels[i];
      if (t.node_a == from || t.node_b == from) {
        // Neighbours at the junction: only the far end must stay clear.
        const Eigen::Vector2d far = (t.node_a == from ? t.b : t.a).head<2>();
        if ((far - b).norm() < 0.5 * (width + t.width) + pillar) return false;
        continue;
      }
      const double gap = segment_distance_2d(a, b, t.a.head<2>(), t.b.head<2>());
      if (gap < 0.5 * (width + t.width) + pillar) return false;
    }
    return true;
  }
};

struct Branch {
  int node;
  double heading;
  double width, height;
  double remaining;
  int depth;
};

// Tries to extend `br` by one stretch; returns the new node or -1.
int grow_once(Builder& b, Branch& br, double seg_min, double seg_max, double turn_deg, double grade) {
  for (int attempt = 0; attempt < 8; ++attempt) {
    const double len = std::min(br.remaining, b.rng.uniform(seg_min, seg_max)) * (attempt < 4 ? 1.0 : 0.6);
    if (len < 4.0) return -1;
    const double heading = br.heading + b.rng.uniform(-turn_deg, turn_deg) * kDeg * (1.0 + 0.5 * attempt);
    const Eigen::Vector3d& from = b.w.nodes[br.node].pos;
    Eigen::Vector3d end = from + len * Eigen::Vector3d(std::cos(heading), std::sin(heading), 0.0);
    end.z() = from.z() + len * b.rng.uniform(-grade, grade);
    if (!b.can_place(br.node, end, br.width)) continue;
    const int nb = b.add_node(end);
    b.add_tunnel(br.node, nb, br.width, br.height, true, false);
    br.node = nb;
    br.heading = heading;
    br.remaining -= len;
    return nb;
  }
  return -1;
}

void make_mine(Builder& b) {
  const WorldConfig& c = b.w.config;
  const double hi_w = std::max(c.min_width_m, std::min(c.max_width_m, 10.0));
  const double gal_w_hi = std::max(c.min_width_m, std::min(6.0, c.max_width_m));
  const double gal_h_hi = std::max(c.min_height_m, std::min(5.0, c.max_height_m));
  const double main_w = c.main_width_m > 0 ? c.main_width_m : b.rng.uniform(std::min(6.0, hi_w), hi_w);
  const double main_h = b.rng.uniform(std::max(c.min_height_m, std::min(4.5, c.max_height_m)), c.max_height_m);
  const double main_len = c.main_length_m > 0 ? c.main_length_m : std::max(100.0, c.length_m / 3.0);
  std::vector<Branch> queue;

  // Main drift: long, gently winding, the spine of the network.
  Branch main{b.add_node({0, 0, 0}), 0.0, main_w, main_h, main_len, 0};
  b.w.main_drift.push_back(main.node);
  const int panel_start = 4, panel_end = 9;  // a run of identical cross-cuts: looks alike
  const double panel_spacing = b.rng.uniform(22.0, 30.0);
  const double panel_len = b.rng.uniform(30.0, 45.0);
  const double panel_w = b.rng.uniform(c.min_width_m, gal_w_hi);
  int seg = 0;
  while (main.remaining > 4.0) {
    const bool chamber = c.chamber && seg == 2;
    const bool panel = seg >= panel_start && seg < panel_end;
    Branch probe = main;
    int nb = -1;
    if (chamber) {
      probe.width = b.rng.uniform(16.0, 22.0);
      probe.height = b.rng.uniform(7.0, 9.0);
      nb = grow_once(b, probe, 30.0, 40.0, std::min(8.0, c.main_turn_deg), 0.0);
      if (nb >= 0) b.w.tunnels.back().chamber = true;
    } else if (panel) {
      nb = grow_once(b, probe, panel_spacing, panel_spacing, 0.0, 0.0);  // straight, level
    } else {
      nb = grow_once(b, probe, 20.0, 45.0, c.main_turn_deg, 0.03);
    }
    if (nb < 0) break;
    main.node = probe.node;
    main.heading = probe.heading;
    main.remaining = probe.remaining;
    b.w.main_drift.push_back(nb);
    ++seg;
    if (panel) {
      for (int side : {-1, 1}) {
        Branch cc{nb, main.heading + side * 90 * kDeg, panel_w, std::min(gal_h_hi, main_h), panel_len, 2};
        Branch probe2 = cc;
        grow_once(b, probe2, panel_len, panel_len, 0.0, 0.0);
      }
    } else if (!chamber && b.rng.chance(0.6)) {
      const double side = b.rng.chance(0.5) ? 1.0 : -1.0;
      queue.push_back({nb, main.heading + side * b.rng.uniform(60, 110) * kDeg, b.rng.uniform(c.min_width_m, gal_w_hi),
                       b.rng.uniform(c.min_height_m, gal_h_hi), b.rng.uniform(60, 250), 1});
    }
  }

  // Side galleries, breadth first, until the network is long enough.
  size_t head = 0;
  for (int guard = 0; guard < 20000 && b.w.total_length_m() < c.length_m; ++guard) {
    if (head == queue.size()) {
      // Everything ran out: start a new gallery from a node with a free side.
      const int n = b.rng.index(static_cast<int>(b.w.nodes.size()));
      if (b.w.nodes[n].tunnels.size() >= 3) continue;
      const Tunnel& t = b.w.tunnels[b.w.nodes[n].tunnels[0]];
      const double base = std::atan2(t.dir2.y(), t.dir2.x());
      queue.push_back({n, base + (b.rng.chance(0.5) ? 1 : -1) * b.rng.uniform(60, 120) * kDeg,
                       b.rng.uniform(c.min_width_m, gal_w_hi), b.rng.uniform(c.min_height_m, gal_h_hi),
                       b.rng.uniform(60, 250), 1});
    }
    Branch br = queue[head++];
    const int nb = grow_once(b, br, 15.0, 40.0, 30.0, 0.04);
    if (nb < 0) continue;
    if (br.remaining > 4.0) queue.push_back(br);
    if (br.depth < 3 && b.rng.chance(0.3)) {
      const double side = b.rng.chance(0.5) ? 1.0 : -1.0;
      queue.push_back({nb, br.heading + side * b.rng.uniform(50, 110) * kDeg, b.rng.uniform(c.min_width_m, gal_w_hi),
                       b.rng.uniform(c.min_height_m, gal_h_hi), b.rng.uniform(40, 200), br.depth + 1});
    }
  }
}

// Indoor basement: a grid of long straight corridors of one profile, a spanning tree of
// the grid plus extra links until the length is reached, and one hall.
void make_corridors(Builder& b) {
  const WorldConfig& c = b.w.config;
  const double sx = std::round(b.rng.uniform(30.0, 40.0)), sy = std::round(b.rng.uniform(20.0, 28.0));
  int nx = 2, ny = 2;
  auto full_len = [&](int x, int y) { return (x - 1) * y * sx + x * (y - 1) * sy; };
  while (full_len(nx, ny) < 1.6 * c.length_m) (nx * sx <= ny * sy * 1.5 ? nx : ny)++;
  const double width = 2.4;  // one profile everywhere: self-similar on purpose
  const double height = 2.8;
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x) b.add_node({x * sx, y * sy, 0.0});
  struct E { int a, bb; };
  std::vector<E> edges;
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x) {
      if (x + 1 < nx) edges.push_back({y * nx + x, y * nx + x + 1});
      if (y + 1 < ny) edges.push_back({y * nx + x, (y + 1) * nx + x});
    }
  for (size_t i = edges.size(); i > 1; --i) std::swap(edges[i - 1], edges[b.rng.index(static_cast<int>(i))]);
  std::vector<int> parent(nx * ny);
  for (size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int>(i);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  std::vector<bool> used(edges.size(), false);
  double total = 0;
  for (size_t i = 0; i < edges.size(); ++i) {
    // Row 0 is the main corridor: always fully present.
    const bool main_row = edges[i].a < nx && edges[i].bb < nx;
    const int ra = find(edges[i].a), rb = find(edges[i].bb);
    if (ra != rb || main_row) {
      parent[ra] = rb;
      used[i] = true;
      total += (b.w.nodes[edges[i].a].pos - b.w.nodes[edges[i].bb].pos).norm();
    }
  }
  for (size_t i = 0; i < edges.size() && total < c.length_m; ++i)
    if (!used[i]) {
      used[i] = true;
      total += (b.w.nodes[edges[i].a].pos - b.w.nodes[edges[i].bb].pos).norm();
    }
  const int hall = c.chamber ? b.rng.index(static_cast<int>(edges.size())) : -1;
  for (size_t i = 0; i < edges.size(); ++i) {
    if (!used[i] && static_cast<int>(i) != hall) continue;
    const bool main_row = edges[i].a < nx && edges[i].bb < nx;
    const int a = std::min(edges[i].a, edges[i].bb), bb = std::max(edges[i].a, edges[i].bb);
    if (static_cast<int>(i) == hall) b.add_tunnel(a, bb, std::min(10.0, 0.45 * std::min(sx, sy)), 4.5, false, true);
    else b.add_tunnel(a, bb, main_row ? 3.0 : width, height, false, false);
  }
  for (int x = 0; x < nx; ++x) b.w.main_drift.push_back(x);
}

void build_hash(SimWorld& w) {
  const double margin = w.noise_bound + 1.0;
  Eigen::Vector2d lo(1e18, 1e18), hi(-1e18, -1e18);
  for (const auto& t : w.tunnels) {
    const double r = 0.5 * t.width + margin;
    lo = lo.cwiseMin(t.a.head<2>().cwiseMin(t.b.head<2>()) - Eigen::Vector2d(r, r));
    hi = hi.cwiseMax(t.a.head<2>().cwiseMax(t.b.head<2>()) + Eigen::Vector2d(r, r));
  }
  w.grid_min = lo;
  w.grid_nx = std::max(1, static_cast<int>(std::ceil((hi.x() - lo.x()) / w.cell_m)));
  w.grid_ny = std::max(1, static_cast<int>(std::ceil((hi.y() - lo.y()) / w.cell_m)));
  std::vector<std::vector<int>> cells(static_cast<size_t>(w.grid_nx) * w.grid_ny);
  const double half_diag = w.cell_m * std::sqrt(0.5);
  for (size_t ti = 0; ti < w.tunnels.size(); ++ti) {
    const Tunnel& t = w.tunnels[ti];
    const double r = 0.5 * t.width + margin;
    const Eigen::Vector2d tlo = t.a.head<2>().cwiseMin(t.b.head<2>()) - Eigen::Vector2d(r, r);
    const Eigen::Vector2d thi = t.a.head<2>().cwiseMax(t.b.head<2>()) + Eigen::Vector2d(r, r);
    const int x0 = std::max(0, static_cast<int>((tlo.x() - lo.x()) / w.cell_m));
    const int y0 = std::max(0, static_cast<int>((tlo.y() - lo.y()) / w.cell_m));
    const int x1 = std::min(w.grid_nx - 1, static_cast<int>((thi.x() - lo.x()) / w.cell_m));
    const int y1 = std::min(w.grid_ny - 1, static_cast<int>((thi.y() - lo.y()) / w.cell_m));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d centre = lo + w.cell_m * Eigen::Vector2d(x + 0.5, y + 0.5);
        if (segment_distance_2d(centre, centre, t.a.head<2>(), t.b.head<2>()) <= r + half_diag)
          cells[static_cast<size_t>(y) * w.grid_nx + x].push_back(static_cast<int>(ti));
      }
  }
  w.cell_begin.assign(cells.size() + 1, 0);
  w.cell_items.clear();
  for (size_t i = 0; i < cells.size(); ++i) {
    w.cell_begin[i] = static_cast<int>(w.cell_items.size());
    w.cell_items.insert(w.cell_items.end(), cells[i].begin(), cells[i].end());
  }
  w.cell_begin[cells.size()] = static_cast<int>(w.cell_items.size());
}

}  // namespace

SimWorld make_world(const WorldConfig& config) {
  if (!(config.length_m > 0)) throw std::invalid_argument("world length must be positive");
  if (!(config.min_width_m > 0 && config.min_width_m <= config.max_width_m))
    throw std::invalid_argument("tunnel widths: need 0 < min <= max");
  if (!(config.min_height_m > 0 && config.min_height_m <= config.max_height_m))
    throw std::invalid_argument("tunnel heights: need 0 < min <= max");
  SimWorld w;
  w.config = config;
  w.noise_seed = splitmix64(config.seed ^ 0x5EEDull);
  const double r = std::max(0.0, config.roughness);
  if (config.type == WorldType::Mine) {
    w.noise = {{0.22 * r, 3.0}, {0.09 * r, 0.9}};
    w.cell_m = 6.0;
  } else {
    w.noise = {{0.015 * r, 2.0}, {0.006 * r, 0.5}};
    w.cell_m = 4.0;
  }
  w.noise_bound = 0;
  w.noise_lipschitz = 0;
  for (const auto& o : w.noise) {
    w.noise_bound += o.amplitude;
    // Typical slope, not the worst case: rare overshoots are caught by the bisection.
    w.noise_lipschitz += 2.5 * o.amplitude / o.scale;
  }
  Builder b{w, Rng(splitmix64(config.seed)), config.type == WorldType::Mine ? 5.0 : 2.0};
  if (config.type == WorldType::Mine) make_mine(b);
  else make_corridors(b);
  build_hash(w);
  return w;
}

}  // namespace frame::sim
