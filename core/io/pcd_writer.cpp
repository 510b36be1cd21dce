#include "core/io/pcd_writer.hpp"

#include <cstring>

namespace frame {

std::string encode_pcd_binary(const Cloud& points) {
  const std::string n = std::to_string(points.size());
  std::string out =
      "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
      "WIDTH " + n + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + n + "\nDATA binary\n";
  constexpr size_t kPointBytes = 3 * sizeof(float);
  static_assert(sizeof(Cloud::value_type) == kPointBytes, "a Cloud point is three packed floats");
  const size_t header = out.size();
  out.resize(header + points.size() * kPointBytes);
  if (!points.empty()) std::memcpy(out.data() + header, points.data(), points.size() * kPointBytes);
  return out;
}

}  // namespace frame
