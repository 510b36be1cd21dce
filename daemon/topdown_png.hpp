// Top-down pictures of maps: points projected on the xy plane, one colour a robot, drawn
// into panels side by side (the demo's "before", "after" and a zoom into an overlap).
// Layers are blended, not painted over one another: a pixel that two robots' points share
// takes the mean of their colours, so aligned walls show one blended line and a misaligned
// pair two lines of different colours. libpng, RGB; text in a built-in 5x7 font (upper case).
#pragma once

#include "core/common/types.hpp"

#include <array>
#include <map>
#include <string>
#include <vector>

namespace frame::daemon {

struct MapLayer {
  Cloud points;                      // already in the panel's frame
  std::array<uint8_t, 3> rgb{255, 255, 255};
  std::string robot;                 // legend entry
};

struct Panel {
  std::vector<MapLayer> layers;
  std::string caption;               // drawn above the panel
};

// Distinct colours for robot i (cycled).
std::array<uint8_t, 3> robot_colour(size_t i);

struct TopdownOptions {
  std::string title;
  std::map<std::string, std::string> sensors;  // robot -> what the legend says of it (its LiDAR)
  int panel_px = 600;
  // Side of the zoom panel's square (m): at 600 px, 16 m is 37 px a metre, so a 0.3 m
  // offset between two robots' walls is 11 px, two separate lines.
  double zoom_m = 16.0;
  // The zoom panel shows a horizontal slice (|z - median z of the box| <= slice_m): wall
  // cross-sections, not the ceiling that covers a tunnel from above.
  double slice_m = 0.6;
};

// Where the zoom panel looks: the centre of the square of side zoom_m where points of at
// least two layers coincide most (points of the layers other than the box's densest one).
struct ZoomBox {
  bool found = false;
  Eigen::Vector2f centre{0, 0};
  size_t overlap_points = 0;
};
ZoomBox find_overlap(const Panel& merged, double box_m);

// [title] / before | after | zoom into find_overlap(after) / legend; every panel has a
// scale bar. Throws std::runtime_error when the file cannot be written (nothing is left
// half-written: core/io/atomic_file.hpp).
void write_before_after_png(const std::string& path, const Panel& before, const Panel& after,
                            const TopdownOptions& options = {});

}  // namespace frame::daemon
