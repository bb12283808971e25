#pragma once
// `hsure-infer reconstruct`: 3D from a user-supplied absolute phase map of the
// highest frequency, so a user can check our triangulation on their own rig.
//   OUT/points.ply     binary PLY, vertex scalars height_mm and phase
//   OUT/height_mm.tiff float32, NaN where invalid
//   OUT/xyz.tiff       float32, 3 samples per pixel (X, Y, Z in mm)
//   OUT/height.png     colour-mapped height with its range
//   OUT/summary.json   counts and height statistics
#include <optional>
#include <string>

#include "fpp/calibration.h"
#include "fpp/triangulation.h"

namespace hsure::infer {

struct ReconstructOptions {
  std::string phase;  // float32 TIFF, or file.h5:/dataset
  std::string calib;  // calibration YAML
  std::string out;
  std::optional<std::string> mask;  // 8-bit image, nonzero = valid
  fpp::CalibrationOverrides overrides;
};

// Reads a phase map from a TIFF (single channel) or an HDF5 dataset.
cv::Mat load_phase_map(const std::string& spec);

struct ReconstructSummary {
  int width = 0, height = 0;
  int num_points = 0;
  int num_skipped = 0;
  double height_min_mm = 0, height_max_mm = 0, height_mean_mm = 0;
};

ReconstructSummary reconstruct(const ReconstructOptions& options);

}  // namespace hsure::infer
