#pragma once
// Binary little-endian PLY point clouds with per-vertex float scalar fields,
// which CloudCompare shows as scalar fields and Open3D reads as points.
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

namespace hsure::fpp {

struct PlyScalar {
  std::string name;  // e.g. "height_mm", "s_phi"; [A-Za-z0-9_] only
  cv::Mat values;    // CV_32F map of the xyz map's size
};

// Writes the pixels where valid != 0 (and xyz is finite) as vertices
// (float x, y, z, then one float property per scalar), atomically.
// Returns the vertex count.
std::size_t write_ply(const std::string& path, const cv::Mat& xyz, const cv::Mat& valid,
                      const std::vector<PlyScalar>& scalars = {});

struct PlyCloud {
  std::vector<std::string> properties;  // in file order, x y z first
  std::vector<std::vector<float>> vertices;
};
// Reads a PLY written by write_ply (binary little-endian, float properties).
PlyCloud read_ply(const std::string& path);

}  // namespace hsure::fpp
