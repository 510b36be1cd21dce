#include "daemon/topdown_png.hpp"

#include "core/io/atomic_file.hpp"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace frame::daemon {

std::array<uint8_t, 3> robot_colour(size_t i) {
  static const std::array<std::array<uint8_t, 3>, 8> palette{{{240, 70, 50}, {50, 150, 255}, {80, 220, 80},
                                                              {245, 200, 40}, {200, 100, 240}, {40, 220, 210},
                                                              {250, 140, 200}, {210, 210, 210}}};
  return palette[i % palette.size()];
}

namespace {

using RGB = std::array<uint8_t, 3>;
constexpr RGB kBackground{14, 14, 18};
constexpr RGB kText{235, 235, 235};
constexpr RGB kDim{150, 150, 160};

// 5x7 glyphs, one byte a row, bit 4 the leftmost column.
struct Glyph {
  char c;
  uint8_t rows[7];
};
constexpr Glyph kFont[] = {
    {' ', {0, 0, 0, 0, 0, 0, 0}},
    {'0', {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}}, {'1', {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E}},
    {'2', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}}, {'3', {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E}},
    {'4', {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}}, {'5', {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E}},
    {'6', {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}}, {'7', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08}},
    {'8', {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}}, {'9', {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}},
    {'A', {0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}}, {'B', {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E}},
    {'C', {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E}}, {'D', {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C}},
    {'E', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F}}, {'F', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10}},
    {'G', {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F}}, {'H', {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}},
    {'I', {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}}, {'J', {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C}},
    {'K', {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11}}, {'L', {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F}},
    {'M', {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11}}, {'N', {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11}},
    {'O', {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}}, {'P', {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10}},
    {'Q', {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D}}, {'R', {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11}},
    {'S', {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E}}, {'T', {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}},
    {'U', {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}}, {'V', {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04}},
    {'W', {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A}}, {'X', {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11}},
    {'Y', {0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04}}, {'Z', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F}},
    {':', {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00}}, {'.', {0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C}},
    {',', {0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08}}, {'-', {0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00}},
    {'(', {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02}}, {')', {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08}},
    {'/', {0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00}}, {'_', {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F}},
    {'=', {0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00}}, {'+', {0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00}},
    {'%', {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03}}, {'\'', {0x0C, 0x04, 0x08, 0x00, 0x00, 0x00, 0x00}},
    {'<', {0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02}}, {'>', {0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08}},
    {'!', {0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x04}}, {'?', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04}},
    {'|', {0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}}, {';', {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x04, 0x08}},
};

const Glyph& glyph(char c) {
  if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  for (const auto& g : kFont)
    if (g.c == c) return g;
  for (const auto& g : kFont)
    if (g.c == '?') return g;
  return kFont[0];
}

class Image {
 public:
  Image(int w, int h) : w_(w), h_(h), px_(static_cast<size_t>(w) * h * 3) {
    fill(0, 0, w, h, kBackground);
  }
  int width() const { return w_; }
  int height() const { return h_; }
  void set(int x, int y, const RGB& c) {
    if (x < 0 || y < 0 || x >= w_ || y >= h_) return;
    uint8_t* p = &px_[(static_cast<size_t>(y) * w_ + x) * 3];
    p[0] = c[0], p[1] = c[1], p[2] = c[2];
  }
  void fill(int x, int y, int w, int h, const RGB& c) {
    for (int v = y; v < y + h; ++v)
      for (int u = x; u < x + w; ++u) set(u, v, c);
  }
  void outline(int x, int y, int w, int h, const RGB& c, int t = 1) {
    fill(x, y, w, t, c), fill(x, y + h - t, w, t, c), fill(x, y, t, h, c), fill(x + w - t, y, t, h, c);
  }
  // Returns the width drawn (px).
  int text(int x, int y, const std::string& s, const RGB& c, int scale = 2) {
    int cx = x;
    for (char ch : s) {
      const Glyph& g = glyph(ch);
      for (int r = 0; r < 7; ++r)
        for (int col = 0; col < 5; ++col)
          if (g.rows[r] & (0x10 >> col)) fill(cx + col * scale, y + r * scale, scale, scale, c);
      cx += 6 * scale;
    }
    return cx - x;
  }
  static int text_width(const std::string& s, int scale = 2) { return static_cast<int>(s.size()) * 6 * scale; }
  const uint8_t* row(int y) const { return &px_[static_cast<size_t>(y) * w_ * 3]; }

 private:
  int w_, h_;
  std::vector<uint8_t> px_;
};

// What a panel shows: metres -> pixels, north up; optionally a horizontal slice.
struct View {
  float cx = 0, cy = 0;          // metres at the panel's centre
  float px_per_m = 1;
  float zlo = -1e30f, zhi = 1e30f;
  int dot = 1;                   // a point is dot x dot pixels (the zoom's sparse slice: 2)
};

View fit(const Panel& p, int size) {
  float xmin = 1e30f, xmax = -1e30f, ymin = 1e30f, ymax = -1e30f;
  for (const auto& l : p.layers)
    for (const auto& q : l.points) {
      xmin = std::min(xmin, q.x()), xmax = std::max(xmax, q.x());
      ymin = std::min(ymin, q.y()), ymax = std::max(ymax, q.y());
    }
  View v;
  if (xmin > xmax) return v;
  const float margin = 12.0f;
  const float span = std::max({xmax - xmin, ymax - ymin, 1.0f});
  v.px_per_m = (static_cast<float>(size) - 2 * margin) / span;
  v.cx = (xmin + xmax) / 2, v.cy = (ymin + ymax) / 2;
  return v;
}

// The panel at (x0, y0), size x size: per pixel, which layers have points there (a bit each)
// and how many points; the colour is the mean of the layers present, the brightness grows
// with the count (walls seen from above many times are brighter).
void draw_points(Image& img, int x0, int y0, int size, const Panel& panel, const View& view) {
  std::vector<uint32_t> mask(static_cast<size_t>(size) * size, 0);
  std::vector<uint16_t> count(static_cast<size_t>(size) * size, 0);
  for (size_t li = 0; li < panel.layers.size(); ++li)
    for (const auto& p : panel.layers[li].points) {
      if (p.z() < view.zlo || p.z() > view.zhi) continue;
      const long u = std::lround(size / 2.0f + (p.x() - view.cx) * view.px_per_m);
      const long v = std::lround(size / 2.0f - (p.y() - view.cy) * view.px_per_m);
      for (long dv = 0; dv < view.dot; ++dv)
        for (long du = 0; du < view.dot; ++du) {
          if (u + du < 0 || v + dv < 0 || u + du >= size || v + dv >= size) continue;
          const size_t i = static_cast<size_t>(v + dv) * size + static_cast<size_t>(u + du);
          if (count[i] < 65535) ++count[i];
          mask[i] |= 1u << (li % 32);
        }
    }
  for (int v = 0; v < size; ++v)
    for (int u = 0; u < size; ++u) {
      const size_t i = static_cast<size_t>(v) * size + u;
      if (!count[i]) continue;
      float rgb[3] = {0, 0, 0};
      int n = 0;
      for (size_t li = 0; li < panel.layers.size() && li < 32; ++li)
        if (mask[i] & (1u << li)) {
          for (int k = 0; k < 3; ++k) rgb[k] += panel.layers[li].rgb[k];
          ++n;
        }
      const float b = std::min(1.0f, 0.45f + 0.18f * std::log2(1.0f + count[i]));
      RGB c;
      for (int k = 0; k < 3; ++k) c[k] = static_cast<uint8_t>(std::min(255.0f, rgb[k] / n * b));
      img.set(x0 + u, y0 + v, c);
    }
}

// A round length near a fifth of the panel, with its label.
void scale_bar(Image& img, int x0, int y0, int size, const View& view) {
  const double panel_m = size / view.px_per_m;
  double len = 0.5;
  for (double c : {0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0})
    if (c <= panel_m / 5) len = c;
  const int px = std::max(1, static_cast<int>(std::lround(len * view.px_per_m)));
  const int x = x0 + 14, y = y0 + size - 22;
  img.fill(x - 4, y - 6, px + 8 + Image::text_width(" 1000 M"), 24, {30, 30, 36});
  img.fill(x, y + 4, px, 4, kText);
  img.fill(x, y, 2, 12, kText);
  img.fill(x + px - 2, y, 2, 12, kText);
  char label[32];
  if (len < 1) std::snprintf(label, sizeof label, "%.1f M", len);
  else std::snprintf(label, sizeof label, "%.0f M", len);
  img.text(x + px + 8, y - 1, label, kText);
}

}  // namespace

ZoomBox find_overlap(const Panel& merged, double box_m) {
  ZoomBox best;
  if (merged.layers.size() < 2 || !(box_m > 0)) return best;
  // Cells of half the box; a box is 2x2 cells. Its score: the points of every layer but
  // its densest one, i.e. how much of the box a second robot shares.
  const double cell = box_m / 2;
  const size_t L = merged.layers.size();
  std::map<std::pair<long, long>, std::vector<size_t>> cells;
  for (size_t li = 0; li < L; ++li)
    for (const auto& p : merged.layers[li].points) {
      auto& c = cells[{static_cast<long>(std::floor(p.x() / cell)), static_cast<long>(std::floor(p.y() / cell))}];
      if (c.empty()) c.assign(L, 0);
      ++c[li];
    }
  for (const auto& [key, counts] : cells) {
    std::vector<size_t> sum(L, 0);
    for (long dx = 0; dx < 2; ++dx)
      for (long dy = 0; dy < 2; ++dy) {
        auto it = cells.find({key.first + dx, key.second + dy});
        if (it == cells.end()) continue;
        for (size_t li = 0; li < L; ++li) sum[li] += it->second[li];
      }
    size_t total = 0, top = 0;
    for (size_t s : sum) total += s, top = std::max(top, s);
    const size_t shared = total - top;
    if (shared > best.overlap_points) {
      best.found = true;
      best.overlap_points = shared;
      best.centre = Eigen::Vector2f(static_cast<float>((key.first + 1) * cell), static_cast<float>((key.second + 1) * cell));
    }
  }
  return best;
}

void write_before_after_png(const std::string& path, const Panel& before, const Panel& after,
                            const TopdownOptions& o) {
  const int size = std::max(200, o.panel_px);
  const int gap = 6, title_h = o.title.empty() ? 8 : 40, caption_h = 26, legend_h = 64;
  const int width = 3 * size + 2 * gap;
  const int height = title_h + caption_h + size + legend_h;
  Image img(width, height);
  if (!o.title.empty()) img.text((width - Image::text_width(o.title, 3)) / 2, 8, o.title, kText, 3);
  const int y0 = title_h + caption_h;

  // Before and after, each fitted to its own points.
  const View vb = fit(before, size), va = fit(after, size);
  const int xb = 0, xa = size + gap, xz = 2 * (size + gap);
  for (int x : {xb, xa, xz}) img.fill(x, y0, size, size, {22, 22, 28});
  draw_points(img, xb, y0, size, before, vb);
  draw_points(img, xa, y0, size, after, va);
  scale_bar(img, xb, y0, size, vb);
  scale_bar(img, xa, y0, size, va);
  img.text(xb + 4, title_h + 4, before.caption.empty() ? "BEFORE: EACH MAP IN ITS OWN FRAME" : before.caption, kText);
  img.text(xa + 4, title_h + 4, after.caption.empty() ? "AFTER: MERGED" : after.caption, kText);

  // The zoom: a horizontal slice of the box where two robots' points coincide most.
  const ZoomBox box = find_overlap(after, o.zoom_m);
  if (box.found) {
    View vz;
    vz.cx = box.centre.x(), vz.cy = box.centre.y();
    vz.px_per_m = static_cast<float>(size / o.zoom_m);
    vz.dot = 2;
    std::vector<float> zs;
    const float h = static_cast<float>(o.zoom_m / 2);
    for (const auto& l : after.layers)
      for (const auto& p : l.points)
        if (std::abs(p.x() - vz.cx) <= h && std::abs(p.y() - vz.cy) <= h) zs.push_back(p.z());
    if (!zs.empty()) {
      std::nth_element(zs.begin(), zs.begin() + static_cast<long>(zs.size() / 2), zs.end());
      const float zm = zs[zs.size() / 2];
      vz.zlo = zm - static_cast<float>(o.slice_m), vz.zhi = zm + static_cast<float>(o.slice_m);
    }
    draw_points(img, xz, y0, size, after, vz);
    scale_bar(img, xz, y0, size, vz);
    // A 0.3 m reference next to the scale bar: what a 0.3 m misalignment would look like.
    const int ref_px = static_cast<int>(std::lround(0.3 * vz.px_per_m));
    const int rx = xz + size - 150, ry = y0 + size - 30;
    img.fill(rx - 6, ry - 6, 146, 28, {30, 30, 36});
    img.fill(rx, ry, 2, 16, kText);
    img.fill(rx + ref_px, ry, 2, 16, kText);
    img.text(rx + ref_px + 8, ry + 2, "0.3 M", kText);
    // The box on the after panel.
    const int bw = static_cast<int>(std::lround(o.zoom_m * va.px_per_m));
    const int bu = xa + static_cast<int>(std::lround(size / 2.0f + (vz.cx - va.cx) * va.px_per_m)) - bw / 2;
    const int bv = y0 + static_cast<int>(std::lround(size / 2.0f - (vz.cy - va.cy) * va.px_per_m)) - bw / 2;
    img.outline(bu, bv, std::max(bw, 3), std::max(bw, 3), {255, 255, 255}, 2);
    char cap[96];
    std::snprintf(cap, sizeof cap, "ZOOM: %.0f M BOX, SLICE +-%.1f M", o.zoom_m, o.slice_m);
    img.text(xz + 4, title_h + 4, cap, kText);
  } else {
    img.text(xz + 20, y0 + size / 2, "NO OVERLAP OF TWO MAPS TO ZOOM INTO", kDim);
    img.text(xz + 4, title_h + 4, "ZOOM", kText);
  }

  // Legend: robot, colour, sensor; and how to read the blend.
  int lx = 10;
  const int ly = y0 + size + 10;
  std::vector<const MapLayer*> seen;
  for (const Panel* p : {&before, &after})
    for (const auto& l : p->layers)
      if (std::none_of(seen.begin(), seen.end(), [&](const MapLayer* s) { return s->robot == l.robot; }))
        seen.push_back(&l);
  for (const MapLayer* l : seen) {
    img.fill(lx, ly, 16, 16, l->rgb);
    std::string label = l->robot;
    auto s = o.sensors.find(l->robot);
    if (s != o.sensors.end() && !s->second.empty()) label += ": " + s->second;
    lx += 22 + img.text(lx + 22, ly + 1, label, kText) + 24;
  }
  img.text(10, ly + 28,
           "COLOURS BLEND WHERE ROBOTS SHARE A POINT; A WALL DRAWN TWICE IN TWO COLOURS IS A MISALIGNMENT", kDim);

  write_file_atomic(path, [&](const std::string& tmp) {
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw std::runtime_error(path + ": cannot write");
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    if (!png || !info || setjmp(png_jmpbuf(png))) {
      png_destroy_write_struct(&png, &info);
      std::fclose(f);
      throw std::runtime_error(path + ": libpng failed");
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, static_cast<png_uint_32>(img.width()), static_cast<png_uint_32>(img.height()), 8,
                 PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int v = 0; v < img.height(); ++v) png_write_row(png, const_cast<uint8_t*>(img.row(v)));
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    if (std::fclose(f) != 0) throw std::runtime_error(path + ": cannot write");
  });
}

}  // namespace frame::daemon
