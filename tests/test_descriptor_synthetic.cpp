// The fourier descriptor on ray-cast synthetic scenes: no data needed.
#include "core/descriptor/descriptor.hpp"
#include "core/descriptor/pair_distances.hpp"
#include "core/scan/range_image.hpp"
#include "core/scan/sensor.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>

namespace frame {
namespace {

// A 2D floor plan extruded between a floor (z = 0) and a ceiling: wall segments.
struct Scene {
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> walls;
  double ceiling = 3.5;
};

void add_box(Scene& s, double x0, double y0, double x1, double y1) {
  const Eigen::Vector2d a(x0, y0), b(x1, y0), c(x1, y1), d(x0, y1);
  s.walls.insert(s.walls.end(), {{a, b}, {b, c}, {c, d}, {d, a}});
}

// An L-shaped hall with pillars and a side room: no symmetry a yaw could alias with.
Scene make_scene() {
  Scene s;
  const std::vector<Eigen::Vector2d> outline = {{-10, -6}, {14, -6}, {14, 3}, {4, 3}, {4, 12}, {-10, 12}};
  for (size_t i = 0; i < outline.size(); ++i) s.walls.push_back({outline[i], outline[(i + 1) % outline.size()]});
  add_box(s, -2.0, -1.0, -1.4, -0.4);
  add_box(s, 6.0, -2.5, 6.5, -2.0);
  add_box(s, -7.0, 7.0, -5.0, 8.5);
  add_box(s, 1.0, 6.0, 1.3, 9.0);
  add_box(s, 9.0, 0.5, 11.5, 1.2);
  return s;
}

// Distance along a unit ray (origin o, direction d, world frame) to the first surface.
double cast(const Scene& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  double best = 1e9;
  if (d.z() < -1e-9) best = std::min(best, -o.z() / d.z());
  if (d.z() > 1e-9) best = std::min(best, (s.ceiling - o.z()) / d.z());
  for (const auto& [a, b] : s.walls) {
    // Solve o.xy + t d.xy = a + u (b - a) for t >= 0, u in [0, 1].
    const Eigen::Vector2d e = b - a, oa = a - o.head<2>();
    const double den = d.x() * (-e.y()) - d.y() * (-e.x());
    if (std::abs(den) < 1e-12) continue;
    const double t = (oa.x() * (-e.y()) - oa.y() * (-e.x())) / den;
    const double u = (d.x() * oa.y() - d.y() * oa.x()) / den;
    if (t > 0 && u >= 0 && u <= 1) best = std::min(best, t);
  }
  return best;
}

// A spinning LiDAR at pose T_world_sensor: `beams` rings evenly in [vmin, vmax] deg,
// `columns` azimuth steps.
Cloud simulate(const Scene& s, const Pose& T, int beams, double vmin, double vmax, int columns = 1024) {
  Cloud out;
  for (int b = 0; b < beams; ++b) {
    const double e = (vmin + b * (vmax - vmin) / (beams - 1)) * M_PI / 180.0;
    for (int c = 0; c < columns; ++c) {
      const double a = 2.0 * M_PI * c / columns;
      const Eigen::Vector3d dir_s(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
      const double t = cast(s, T.translation(), T.linear() * dir_s);
      if (t < 80.0) out.push_back((dir_s * t).cast<float>());
    }
  }
  return out;
}

Pose pose_at(double x, double y, double yaw_deg, double roll_deg = 0, double pitch_deg = 0) {
  Pose T = Pose::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(pitch_deg * M_PI / 180, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(roll_deg * M_PI / 180, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, 1.2);
  return T;
}

double yaw_of(const Pose& T) {
  const Pose L = leveled_frame(T);
  return std::atan2(L.linear()(1, 0), L.linear()(0, 0));
}

double angle_error_deg(double a, double b) { return std::abs(std::remainder(a - b, 2 * M_PI)) * 180 / M_PI; }

float qdist(const Descriptor& a, const Descriptor& b) {
  float s = 0;
  for (size_t i = 0; i < a.q.size(); ++i) s += (a.q[i] - b.q[i]) * (a.q[i] - b.q[i]);
  return std::sqrt(s);
}

struct Fixture : ::testing::Test {
  Scene scene = make_scene();
  std::unique_ptr<DescriptorBackend> backend = make_descriptor_backend(DescriptorConfig{});
  Descriptor at(const Pose& T, int beams = 64, double vmin = -45, double vmax = 45) const {
    return backend->compute(simulate(scene, T, beams, vmin, vmax), T, {});
  }
};

TEST(DescriptorRegistry, SizesAndUnknownBackend) {
  const auto b = make_descriptor_backend(DescriptorConfig{});
  EXPECT_EQ(b->name(), "fourier");
  EXPECT_LE(b->q_size(), 64);
  EXPECT_LE(b->w_size() * sizeof(float), 1024u);
  DescriptorConfig bad;
  bad.backend = "nope";
  try {
    make_descriptor_backend(bad);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("nope"), std::string::npos);
  }
}

TEST_F(Fixture, EmptyScanGivesFullSizeVectors) {
  const Descriptor d = backend->compute({}, Pose::Identity(), {});
  EXPECT_EQ(static_cast<int>(d.q.size()), backend->q_size());
  EXPECT_EQ(static_cast<int>(d.w.size()), backend->w_size());
  for (float v : d.q) EXPECT_TRUE(std::isfinite(v));
}

// Turning the sensor on the spot: q barely moves, the yaw is recovered.
TEST_F(Fixture, YawInvariantQAndYawEstimate) {
  const Descriptor ref = at(pose_at(0, 0, 0));
  const float other_place = qdist(ref, at(pose_at(-6, 9, 0)));
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-180, 180);
  for (int i = 0; i < 6; ++i) {
    const double yaw = U(rng);
    const Descriptor d = at(pose_at(0, 0, yaw));
    EXPECT_LT(qdist(ref, d), 0.1f * other_place) << "yaw " << yaw;
    // own = ref (yaw 0), peer = d: p_own = Rz(0 - yaw)^-1 ... dtheta = yaw_peer - yaw_own.
    const YawEstimate y = backend->estimate_yaw(ref, d);
    EXPECT_LT(angle_error_deg(y.yaw_rad, yaw * M_PI / 180), 2.0) << "yaw " << yaw;
    EXPECT_GT(y.score, 0.8);
    EXPECT_LE(y.score, 1.0);
  }
}

// Roll and pitch are levelled away: a tilted sensor gives the level sensor's yaw.
TEST_F(Fixture, TiltIsLevelled) {
  const Descriptor ref = at(pose_at(0, 0, 0));
  for (const auto& [roll, pitch, yaw] : std::vector<std::array<double, 3>>{{20, 0, 40}, {0, -22, -120}, {12, 15, 170}}) {
    const Pose T = pose_at(0, 0, yaw, roll, pitch);
    const Descriptor d = at(T);
    const YawEstimate y = backend->estimate_yaw(ref, d);
    EXPECT_LT(angle_error_deg(y.yaw_rad, yaw_of(T)), 2.0) << roll << " " << pitch << " " << yaw;
  }
}

// A 16-beam +-10 deg and a 16-beam +-15 deg sensor see the place the 64-beam +-45 one sees.
TEST_F(Fixture, CrossSensorCloserThanAnotherPlace) {
  const Descriptor dense = at(pose_at(1, 1, 30));
  const float other_place = qdist(dense, at(pose_at(-6, 9, 30)));
  for (const auto& [vmin, vmax] : std::vector<std::pair<double, double>>{{-15, 15}, {-10, 10}}) {
    const Descriptor sparse = at(pose_at(1, 1, 30 - 75), 16, vmin, vmax);
    EXPECT_LT(qdist(dense, sparse), 0.35f * other_place) << vmax;
    const YawEstimate y = backend->estimate_yaw(dense, sparse);
    EXPECT_LT(angle_error_deg(y.yaw_rad, -75 * M_PI / 180), 2.0) << vmax;
  }
}

// Five different rooms (sizes, pillars): a 16-beam keyframe 2.2 m from the 64-beam one in
// the same room, and turned, is nearer to it in q than to the other rooms.
Scene make_room(int i) {
  Scene s;
  const double w = 8.0 + 3.0 * i, d = 6.0 + 2.0 * ((i * 3) % 5);
  add_box(s, -w / 2, -d / 2, w / 2, d / 2);
  add_box(s, -w / 4 + 0.5 * i, d / 4, -w / 4 + 0.5 * i + 0.6, d / 4 + 0.6);
  if (i % 2) add_box(s, w / 4, -d / 4 - 1.0, w / 4 + 1.5, -d / 4);
  s.ceiling = 3.0 + 0.3 * i;
  return s;
}

TEST(DescriptorSynthetic, NearbyKeyframesAreNearestInQ) {
  const auto backend = make_descriptor_backend(DescriptorConfig{});
  std::vector<Descriptor> db;
  for (int i = 0; i < 5; ++i) {
    const Pose T = pose_at(-1.0, -0.5, 0);
    db.push_back(backend->compute(simulate(make_room(i), T, 64, -45, 45), T, {}));
  }
  for (int i = 0; i < 5; ++i) {
    const Pose T = pose_at(1.0, 0.5, 70.0 * i, 5.0, -8.0);
    const Descriptor d = backend->compute(simulate(make_room(i), T, 16, -15, 15), T, {});
    size_t best = 0;
    for (size_t j = 1; j < db.size(); ++j)
      if (qdist(d, db[j]) < qdist(d, db[best])) best = j;
    EXPECT_EQ(best, static_cast<size_t>(i)) << "room " << i;
  }
}

// A mine drift (5 m wide, 4.5 m high, with a bend and a side gallery) seen by a ground robot
// (16 beams +-15 deg, 0.5 m up) and an aerial one (128 beams +-45 deg, 2.5 m up, pitched)
// at the same place: the band's floor and ceiling returns differ (the ground robot's -5 deg
// beam meets the floor 5.7 m out, the aerial robot's at 29 m), the walls do not, and q
// must see the walls.
Scene make_drift() {
  Scene s;
  s.ceiling = 4.5;
  const std::vector<Eigen::Vector2d> outline = {{-30, -2.5}, {12, -2.5}, {30, -12}, {33, -7}, {17, 2.5},
                                                {4, 2.5},    {4, 20},    {-1, 20},  {-1, 2.5}, {-30, 2.5}};
  for (size_t i = 0; i < outline.size(); ++i) s.walls.push_back({outline[i], outline[(i + 1) % outline.size()]});
  return s;
}

TEST(DescriptorSynthetic, SensorHeightDoesNotChangeQ) {
  const auto backend = make_descriptor_backend(DescriptorConfig{});
  const Scene drift = make_drift();
  auto at = [&](double x, double z, double yaw, double pitch, int beams, double v) {
    Pose T = pose_at(x, 0.0, yaw, 0.0, pitch);
    T.translation().z() = z;
    return backend->compute(simulate(drift, T, beams, -v, v), T, {});
  };
  const Descriptor ground = at(-8.0, 0.5, 0.0, 0.0, 16, 15.0);
  const Descriptor aerial = at(-8.0, 2.5, 50.0, 8.0, 128, 45.0);
  const float other_place = qdist(ground, at(-24.0, 0.5, 0.0, 0.0, 16, 15.0));
  std::printf("[ figures ] ground vs aerial q distance %.3f, another place 16 m away %.3f\n", qdist(ground, aerial),
              other_place);
  EXPECT_LT(qdist(ground, aerial), 0.5f * other_place);
}

// The band the descriptor is computed from holds the walls, not the floor and ceiling: in
// the drift seen by a ground robot 0.5 m up (its -6 .. -1 deg rows meet the floor 4.8 m and
// more out, down the drift's axis), nearly every floor cell is dropped, nearly every cell
// left is a wall, and nearly every wall cell is left.
TEST(RangeImage, DropFloorAndCeilingKeepsTheWalls) {
  const Scene drift = make_drift();
  Pose T = pose_at(-8.0, 0.0, 0.0);
  T.translation().z() = 0.5;
  const RangeImageConfig rc;
  const RangeImage band = project_band(simulate(drift, T, 64, -15.0, 15.0), leveling_rotation(T), rc);
  const RangeImage walls = drop_floor_and_ceiling(band);
  // A cell is a wall's when its horizontal distance is that of the wall somewhere in its
  // sector (horizontal rays at a few azimuths across it), within the wall tolerance.
  constexpr int kRaysPerSector = 6;
  constexpr float kOnWallM = 0.1f;
  auto on_wall = [&](int sector, float rho) {
    float lo = INFINITY, hi = 0.0f;
    for (int i = 0; i <= kRaysPerSector; ++i) {
      const double a = (sector + static_cast<double>(i) / kRaysPerSector) * 2.0 * M_PI / rc.sectors;
      const auto t = static_cast<float>(cast(drift, T.translation(), Eigen::Vector3d(std::cos(a), std::sin(a), 0.0)));
      lo = std::min(lo, t), hi = std::max(hi, t);
    }
    return rho >= lo - kOnWallM && rho <= hi + kOnWallM;
  };
  int in_wall = 0, in_other = 0, kept_wall = 0, kept_other = 0;
  for (int r = 0; r < band.rows; ++r)
    for (int s = 0; s < band.sectors; ++s) {
      const float v = band.at(r, s);
      if (v <= 0.0f) continue;
      const bool wall = on_wall(s, v);
      const bool kept = walls.at(r, s) > 0.0f;
      (wall ? in_wall : in_other) += 1;
      if (kept) (wall ? kept_wall : kept_other) += 1;
    }
  std::printf("[ figures ] band cells: %d wall, %d floor/ceiling; kept %d wall, %d floor/ceiling\n", in_wall, in_other,
              kept_wall, kept_other);
  ASSERT_GE(in_other, 100);  // the band did hold floor returns to drop (down the drift's axis)
  EXPECT_GE(kept_wall, 0.9 * in_wall);
  EXPECT_LE(kept_other, 0.2 * in_other);
  EXPECT_LE(kept_other, 0.02 * (kept_wall + kept_other));
}

// The band projection as one branchy loop a point: the reference every faster kernel of
// project_band must equal to the bit, ties included (a cell keeps the first of equal ranges).
RangeImage reference_band(const Cloud& scan, const Eigen::Matrix3f& R, const RangeImageConfig& config) {
  RangeImage img = blank_range_image(config);
  const float tan_lo = static_cast<float>(std::tan(config.band_low_deg * M_PI / 180.0));
  const float tan_hi = static_cast<float>(std::tan(config.band_high_deg * M_PI / 180.0));
  const float row_scale = static_cast<float>(img.rows) / (tan_hi - tan_lo);
  const float sector_scale = static_cast<float>(img.sectors / (2.0 * M_PI));
  const float min_r2 = static_cast<float>(config.min_range_m * config.min_range_m);
  const float max_r2 = static_cast<float>(config.max_range_m * config.max_range_m);
  for (const auto& p : scan) {
    const float r2 = p.squaredNorm();
    if (r2 < min_r2 || r2 > max_r2) continue;
    const float z = R.row(2) * p;
    const float rho2 = r2 - z * z;
    if ((z < 0.0f && z * z > tan_lo * tan_lo * rho2) || (z > 0.0f && z * z > tan_hi * tan_hi * rho2)) continue;
    const float rho = std::sqrt(rho2);
    const float t = z / rho;
    if (t < tan_lo || t > tan_hi) continue;
    const float x = R.row(0) * p;
    const float y = R.row(1) * p;
    const int row = std::clamp(static_cast<int>((t - tan_lo) * row_scale), 0, img.rows - 1);
    float az = fast_atan2(y, x);
    if (az < 0.0f) az += 6.28318531f;
    const int sector = std::min(img.sectors - 1, static_cast<int>(az * sector_scale));
    const size_t cell = static_cast<size_t>(row) * img.sectors + sector;
    if (img.rho[cell] == 0.0f || rho < img.rho[cell]) {
      img.rho[cell] = rho;
      img.z[cell] = z;
    }
  }
  return img;
}

// Bit equality of two images (rho and z), with the first differing cell on failure.
::testing::AssertionResult same_bits(const RangeImage& a, const RangeImage& b) {
  if (a.rows != b.rows || a.sectors != b.sectors || a.rho.size() != b.rho.size() || a.z.size() != b.z.size())
    return ::testing::AssertionFailure() << "shapes differ";
  for (size_t i = 0; i < a.rho.size(); ++i)
    if (std::memcmp(&a.rho[i], &b.rho[i], sizeof(float)) != 0 || std::memcmp(&a.z[i], &b.z[i], sizeof(float)) != 0)
      return ::testing::AssertionFailure() << "cell " << i << ": rho " << a.rho[i] << " vs " << b.rho[i] << ", z "
                                           << a.z[i] << " vs " << b.z[i];
  return ::testing::AssertionSuccess();
}

// project_band equals the reference to the bit on scans that exercise every branch: simulated
// sensors tilted so that the band cuts through their rings, random points over the whole
// range shell (every elevation, the range limits, both band edges, and the axes, where the
// azimuth folds), points on the band's edges exactly, and sizes that are not a multiple of
// any vector width. Duplicated points test that a cell keeps the first of equal ranges.
TEST(RangeImage, ProjectBandEqualsTheReferenceToTheBit) {
  const Scene drift = make_drift();
  const RangeImageConfig rc;
  int nonempty = 0;
  for (const double roll : {0.0, 4.0, -9.0})
    for (const double pitch : {0.0, 7.0, -3.0}) {
      Pose T = pose_at(-8.0, 0.5, 30.0, roll, pitch);
      T.translation().z() = 0.7;
      const Cloud scan = simulate(drift, T, 32, -20.0, 20.0, 517);
      const RangeImage got = project_band(scan, leveling_rotation(T), rc);
      EXPECT_TRUE(same_bits(got, reference_band(scan, leveling_rotation(T), rc))) << "roll " << roll << " pitch " << pitch;
      nonempty += std::count_if(got.rho.begin(), got.rho.end(), [](float v) { return v > 0.0f; });
    }
  EXPECT_GT(nonempty, 9 * rc.sectors);  // the scans did fill the band

  std::mt19937 rng(12);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f), range(0.0f, 70.0f);
  const float tan_lo = static_cast<float>(std::tan(rc.band_low_deg * M_PI / 180.0));
  const float tan_hi = static_cast<float>(std::tan(rc.band_high_deg * M_PI / 180.0));
  for (int trial = 0; trial < 20; ++trial) {
    Cloud scan;
    const size_t n = 1000 + 37 * trial;  // every remainder modulo 4, 8 and 16
    for (size_t i = 0; i < n; ++i) {
      switch (i % 5) {
        case 0: {  // anywhere in the shell
          Eigen::Vector3f d(u(rng), u(rng), u(rng));
          scan.push_back(d.normalized() * range(rng));
          break;
        }
        case 1: {  // near horizontal, in and around the band
          const float rho = range(rng), a = 3.14159265f * u(rng), t = 0.3f * u(rng);
          scan.emplace_back(rho * std::cos(a), rho * std::sin(a), rho * t);
          break;
        }
        case 2: {  // on a band edge, at an edge of the range, or on an axis
          const float rho = (i % 3 == 0) ? 0.8f : (i % 3 == 1 ? 60.0f : range(rng));
          const float t = (i % 2 == 0) ? tan_lo : tan_hi;
          const Eigen::Vector2f dirs[] = {{1.0f, 0.0f}, {-1.0f, 0.0f}, {0.0f, 1.0f}, {0.0f, -1.0f}, {-0.6f, -0.8f}};
          const Eigen::Vector2f xy = rho * dirs[(i / 5) % 5];
          scan.emplace_back(xy.x(), xy.y(), rho * t);
          break;
        }
        case 3:  // a repeat of an earlier point: equal ranges in one cell
          scan.push_back(scan[rng() % scan.size()]);
          break;
        default: {  // the same cell at a slightly different height: ties in rho, not z
          Eigen::Vector3f p = scan[rng() % scan.size()];
          p.z() = std::nextafter(p.z(), 100.0f);
          scan.push_back(p);
        }
      }
    }
    for (const Eigen::Matrix3f& R : {Eigen::Matrix3f(Eigen::Matrix3f::Identity()),
                                     Eigen::Matrix3f(leveling_rotation(pose_at(0, 0, 10.0 * trial, 3.0 - trial, 0.5 * trial)))}) {
      EXPECT_TRUE(same_bits(project_band(scan, R, rc), reference_band(scan, R, rc))) << "trial " << trial;
      EXPECT_TRUE(same_bits(project_band(Cloud(scan.begin(), scan.begin() + 3), R, rc),
                            reference_band(Cloud(scan.begin(), scan.begin() + 3), R, rc)));
    }
  }
  EXPECT_TRUE(same_bits(project_band(Cloud(), Eigen::Matrix3f::Identity(), rc), reference_band(Cloud(), Eigen::Matrix3f::Identity(), rc)));
}

// A point with a NaN or infinite coordinate is no return: it reaches no cell, wherever it is
// in the scan, and the image is that of the scan without it. Its azimuth and row are NaN, and
// a NaN converted to a cell index lands outside the image.
TEST(RangeImage, NonFinitePointsReachNoCell) {
  const Scene drift = make_drift();
  Pose T = pose_at(-8.0, 0.0, 0.0, 2.0, -1.0);
  T.translation().z() = 0.5;
  const RangeImageConfig rc;
  const Cloud clean = simulate(drift, T, 16, -15.0, 15.0, 301);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  const std::vector<Eigen::Vector3f> bad = {{nan, 1.0f, 0.0f}, {2.0f, nan, 0.1f}, {3.0f, 0.5f, nan}, {nan, nan, nan},
                                            {inf, 0.0f, 0.0f}, {1.0f, -inf, 0.0f}, {4.0f, 0.0f, inf}, {inf, -inf, nan}};
  Cloud dirty;
  for (size_t i = 0; i < clean.size(); ++i) {
    dirty.push_back(clean[i]);
    if (i % 3 == 0) dirty.push_back(bad[i % bad.size()]);
  }
  for (size_t i = 0; i < 5; ++i) dirty.push_back(bad[i]);  // in the tail, past the last whole vector
  EXPECT_TRUE(same_bits(project_band(dirty, leveling_rotation(T), rc), project_band(clean, leveling_rotation(T), rc)));
}

// The pair-distance histogram is the count of binning every pair on its own, by a search
// over the squared edges: on outlines of every size up to and past a vector's width (the
// rows of pairs end at every remainder), with pairs that fall exactly on an edge, inside the
// first and past the last.
TEST(PairDistances, CountsEveryPairInItsBin) {
  std::array<float, kPairDistanceBins + 1> edges2;
  for (int b = 0; b <= kPairDistanceBins; ++b) {
    const float e = 1.0f * std::pow(40.0f, static_cast<float>(b) / kPairDistanceBins);
    edges2[b] = e * e;
  }
  auto reference = [&](const std::vector<Eigen::Vector2f>& pts) {
    std::array<uint64_t, kPairDistanceBins> h{};
    for (size_t i = 0; i < pts.size(); ++i)
      for (size_t j = i + 1; j < pts.size(); ++j) {
        const float d2 = (pts[i] - pts[j]).squaredNorm();
        if (d2 < edges2.front() || d2 >= edges2.back()) continue;
        ++h[std::upper_bound(edges2.begin(), edges2.end(), d2) - edges2.begin() - 1];
      }
    return h;
  };
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-30.0f, 30.0f);
  uint64_t counted = 0;
  for (const size_t n : {0, 1, 2, 3, 4, 5, 7, 8, 9, 16, 17, 63, 250, 401}) {
    std::vector<Eigen::Vector2f> pts;
    for (size_t i = 0; i < n; ++i) {
      if (i % 4 == 3) {  // at an edge's distance (or a rounding off it) from the point before
        const float e = std::sqrt(edges2[rng() % edges2.size()]);
        pts.push_back(pts.back() + Eigen::Vector2f(e, 0.0f));
      } else if (i % 9 == 5) {
        pts.push_back(pts.back() + Eigen::Vector2f(0.1f, 0.2f));  // closer than the first edge
      } else {
        pts.emplace_back(u(rng), u(rng));
      }
    }
    const auto got = pair_distance_histogram(pts, edges2);
    EXPECT_EQ(got, reference(pts)) << n << " points";
    for (const uint64_t c : got) counted += c;
  }
  EXPECT_GT(counted, 50000u);  // the sets did fill the bins
}

TEST(RangeImage, FastAtan2MatchesStd) {
  for (int i = 0; i < 1000; ++i) {
    const float a = static_cast<float>(2 * M_PI * i / 1000.0 - M_PI + 1e-3);
    const float x = std::cos(a) * 3.0f, y = std::sin(a) * 3.0f;
    EXPECT_NEAR(fast_atan2(y, x), std::atan2(y, x), 1e-4);
  }
  EXPECT_EQ(fast_atan2(0.0f, 0.0f), 0.0f);
}

}  // namespace
}  // namespace frame
