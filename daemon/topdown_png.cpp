#include "daemon/topdown_png.hpp"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

namespace frame::daemon {

std::array<uint8_t, 3> robot_colour(size_t i) {
  static const std::array<std::array<uint8_t, 3>, 8> palette{{{230, 80, 60}, {60, 160, 230}, {90, 200, 90},
                                                              {240, 190, 50}, {190, 100, 220}, {60, 210, 200},
                                                              {240, 140, 190}, {200, 200, 200}}};
  return palette[i % palette.size()];
}

namespace {

// Draws one panel into rows [0, size) x [x0, x0 + size) of an RGB image `width` wide.
void draw_panel(std::vector<uint8_t>& img, int width, int x0, int size, const Panel& panel) {
  float xmin = 1e30f, xmax = -1e30f, ymin = 1e30f, ymax = -1e30f;
  for (const auto& l : panel.layers)
    for (const auto& p : l.points) {
      xmin = std::min(xmin, p.x()), xmax = std::max(xmax, p.x());
      ymin = std::min(ymin, p.y()), ymax = std::max(ymax, p.y());
    }
  if (xmin > xmax) return;
  const float margin = 10.0f;
  const float span = std::max({xmax - xmin, ymax - ymin, 1.0f});
  const float scale = (static_cast<float>(size) - 2 * margin) / span;
  const float cx = (xmin + xmax) / 2, cy = (ymin + ymax) / 2;
  // Density per pixel per layer: brighter where walls are seen from above many times.
  std::vector<uint16_t> count(static_cast<size_t>(size) * size, 0);
  std::vector<uint8_t> owner(static_cast<size_t>(size) * size, 255);
  for (size_t li = 0; li < panel.layers.size(); ++li)
    for (const auto& p : panel.layers[li].points) {
      const int u = static_cast<int>(std::lround(size / 2.0f + (p.x() - cx) * scale));
      const int v = static_cast<int>(std::lround(size / 2.0f - (p.y() - cy) * scale));  // north up
      if (u < 0 || v < 0 || u >= size || v >= size) continue;
      const size_t i = static_cast<size_t>(v) * size + u;
      if (count[i] < 65535) ++count[i];
      owner[i] = static_cast<uint8_t>(li);
    }
  for (int v = 0; v < size; ++v)
    for (int u = 0; u < size; ++u) {
      const size_t i = static_cast<size_t>(v) * size + u;
      if (!count[i]) continue;
      const float b = std::min(1.0f, 0.35f + 0.2f * std::log2(1.0f + count[i]));
      const auto& c = panel.layers[owner[i]].rgb;
      uint8_t* px = &img[(static_cast<size_t>(v) * width + x0 + u) * 3];
      for (int k = 0; k < 3; ++k) px[k] = static_cast<uint8_t>(c[k] * b);
    }
}

}  // namespace

void write_topdown_png(const std::string& path, const std::vector<Panel>& panels, int size) {
  const int n = std::max<int>(1, static_cast<int>(panels.size()));
  const int border = 4;
  const int width = n * size + (n - 1) * border;
  std::vector<uint8_t> img(static_cast<size_t>(width) * size * 3, 16);
  for (int i = 1; i < n; ++i)
    for (int v = 0; v < size; ++v)
      for (int b = 0; b < border; ++b) {
        uint8_t* px = &img[(static_cast<size_t>(v) * width + i * (size + border) - border + b) * 3];
        px[0] = px[1] = px[2] = 90;
      }
  for (int i = 0; i < static_cast<int>(panels.size()); ++i) draw_panel(img, width, i * (size + border), size, panels[i]);

  const std::string tmp = path + ".tmp";
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw std::runtime_error(path + ": cannot write");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(f);
    std::remove(tmp.c_str());
    throw std::runtime_error(path + ": libpng failed");
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(size), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int v = 0; v < size; ++v) png_write_row(png, &img[static_cast<size_t>(v) * width * 3]);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  std::fclose(f);
  std::filesystem::rename(tmp, path);
}

}  // namespace frame::daemon
