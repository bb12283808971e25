#pragma once
// Image files: 8/16-bit PNG and float32 TIFF, plus colour-mapped renderings
// of scalar maps with a legend. Writers are atomic (temporary name + rename).
#include <opencv2/core.hpp>
#include <string>

namespace hsure::fpp {

// Reads any image OpenCV decodes, unchanged (depth and channels as stored).
cv::Mat read_image(const std::string& path);
// Reads a single-channel image as CV_32F in its stored units (0..255 for
// 8-bit, 0..65535 for 16-bit, as stored for float TIFF). Colour images are rejected.
cv::Mat read_gray_float(const std::string& path);

// Float input is rounded and clamped to the type's range.
void write_png8(const std::string& path, const cv::Mat& img);
void write_png16(const std::string& path, const cv::Mat& img);
// CV_32F with 1 or 3 channels; for 3 channels the file's samples are in
// channel order (X, Y, Z for an XYZ map), as other TIFF readers expect.
void write_tiff_f32(const std::string& path, const cv::Mat& img);

struct ColormapOptions {
  double lo = 0, hi = 0;  // legend range; lo == hi picks the finite min/max
  std::string label;      // printed under the legend
  int colormap = 20;      // cv::COLORMAP_TURBO
};
// Renders a CV_32F map with the colormap, NaN pixels in grey, and a legend
// bar with the range and label below the image. Returns the range used.
std::pair<double, double> write_colormap_png(const std::string& path, const cv::Mat& values,
                                             const ColormapOptions& options = {});

}  // namespace hsure::fpp
