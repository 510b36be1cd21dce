// Top-down pictures of maps: points projected on the xy plane, one colour a robot, drawn
// into panels side by side (the demo's "before" and "after" the merge). libpng, RGB.
#pragma once

#include "core/common/types.hpp"

#include <array>
#include <string>
#include <vector>

namespace frame::daemon {

struct MapLayer {
  Cloud points;                      // already in the panel's frame
  std::array<uint8_t, 3> rgb{255, 255, 255};
};

struct Panel {
  std::vector<MapLayer> layers;
};

// Distinct colours for robot i (cycled).
std::array<uint8_t, 3> robot_colour(size_t i);

// Each panel is `size` x `size` pixels and fitted to its own points; a thin grey border
// separates panels. Throws std::runtime_error when the file cannot be written.
void write_topdown_png(const std::string& path, const std::vector<Panel>& panels, int size = 800);

}  // namespace frame::daemon
