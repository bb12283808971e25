#pragma once
// Small HDF5 helpers for float32 maps. A map is named "file.h5:/group/dataset".
#include <opencv2/core.hpp>
#include <string>

namespace hsure::data {

struct H5Path {
  std::string file, dataset;
};
// Splits "file.h5:/dataset"; returns nullopt-like empty dataset when spec has no ':/'.
H5Path parse_h5_path(const std::string& spec);
bool is_h5_path(const std::string& spec);

// Reads a 2D dataset (any numeric type) as CV_32F.
cv::Mat read_h5_map(const std::string& file, const std::string& dataset);
// Writes a 2D CV_32F map into a new file (atomically) under dataset.
void write_h5_map(const std::string& file, const std::string& dataset, const cv::Mat& map);

}  // namespace hsure::data
