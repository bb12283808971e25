#include "fpp/image_io.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "util/atomic_file.h"
#include "util/error.h"

namespace hsure::fpp {

namespace {

void write_encoded(const std::string& path, const cv::Mat& img, const std::string& ext,
                   const std::vector<int>& params = {}) {
  std::vector<uchar> buf;
  bool ok = false;
  try {
    ok = cv::imencode(ext, img, buf, params);
  } catch (const cv::Exception& e) {
    throw Error("cannot encode '" + path + "': " + e.what());
  }
  check(ok, "cannot encode '" + path + "' as " + ext);
  write_file_atomic(path, buf.data(), buf.size());
}

cv::Mat to_depth(const cv::Mat& img, int depth) {
  if (img.depth() == depth) return img;
  cv::Mat out;
  img.convertTo(out, depth);  // saturate_cast rounds and clamps
  return out;
}

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

}  // namespace

// OpenCV picks a decoder by the file's content, not its name, and some
// decoders behind it abort the process on a malformed file (a DICOM file
// named .png reached GDCM's assert: found by the fuzzer, tests/fuzz). Only
// the formats a fringe capture comes in reach OpenCV: PNG, TIFF, PGM/PPM,
// BMP and JPEG, recognised by their first bytes.
static bool is_frame_format(const std::string& path) {
  char b[4] = {0, 0, 0, 0};
  std::ifstream(path, std::ios::binary).read(b, 4);
  const std::string head(b, 4);
  return head == "\x89PNG" || head == std::string("II*\0", 4) || head == std::string("MM\0*", 4) ||
         (b[0] == 'P' && b[1] >= '1' && b[1] <= '6') || (b[0] == 'B' && b[1] == 'M') ||
         head.compare(0, 3, "\xff\xd8\xff") == 0;
}

cv::Mat read_image(const std::string& path) {
  check(std::filesystem::is_regular_file(path), "image '" + path + "' does not exist");
  check(is_frame_format(path),
        "cannot decode image '" + path + "': not a PNG, TIFF, PGM/PPM, BMP or JPEG file (corrupt, or another format)");
  cv::Mat img;
  try {
    img = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw Error("cannot decode image '" + path + "': " + e.what());
  }
  check(!img.empty(), "cannot decode image '" + path + "': corrupt or unsupported format (use PNG or TIFF)");
  return img;
}

cv::Mat read_gray_float(const std::string& path) {
  const cv::Mat img = read_image(path);
  check(img.channels() == 1, "image '" + path + "' has " + std::to_string(img.channels()) +
                                 " channels; a single-channel (grey) image is required");
  return to_depth(img, CV_32F);
}

void write_png8(const std::string& path, const cv::Mat& img) { write_encoded(path, to_depth(img, CV_8U), ".png"); }

void write_png16(const std::string& path, const cv::Mat& img) { write_encoded(path, to_depth(img, CV_16U), ".png"); }

void write_tiff_f32(const std::string& path, const cv::Mat& img) {
  check(img.depth() == CV_32F && (img.channels() == 1 || img.channels() == 3),
        "write_tiff_f32 needs a CV_32F map with 1 or 3 channels");
  cv::Mat out = img;
  // OpenCV treats 3-channel data as BGR and stores RGB; reverse so the file holds channel 0 first.
  if (img.channels() == 3) cv::cvtColor(img, out, cv::COLOR_RGB2BGR);
  // OpenCV otherwise stores 3-channel float as lossy SGILOG (LogLuv); force lossless LZW.
  write_encoded(path, out, ".tiff", {cv::IMWRITE_TIFF_COMPRESSION, 5});
}

std::pair<double, double> write_colormap_png(const std::string& path, const cv::Mat& values, const ColormapOptions& o) {
  check(values.type() == CV_32F, "write_colormap_png needs a CV_32F map");
  double lo = o.lo, hi = o.hi;
  if (!(hi > lo)) {
    lo = std::numeric_limits<double>::infinity();
    hi = -lo;
    for (int y = 0; y < values.rows; ++y)
      for (int x = 0; x < values.cols; ++x) {
        const float v = values.at<float>(y, x);
        if (!std::isfinite(v)) continue;
        lo = std::min(lo, double(v));
        hi = std::max(hi, double(v));
      }
    if (!std::isfinite(lo)) lo = 0, hi = 1;
    if (!(hi > lo)) hi = lo + 1e-12 + std::abs(lo) * 1e-6;
  }
  cv::Mat u8(values.size(), CV_8U), nan_mask(values.size(), CV_8U);
  for (int y = 0; y < values.rows; ++y)
    for (int x = 0; x < values.cols; ++x) {
      const float v = values.at<float>(y, x);
      nan_mask.at<uchar>(y, x) = std::isfinite(v) ? 0 : 255;
      const double t = std::isfinite(v) ? std::clamp((v - lo) / (hi - lo), 0.0, 1.0) : 0.0;
      u8.at<uchar>(y, x) = static_cast<uchar>(std::lround(255.0 * t));
    }
  cv::Mat colour;
  cv::applyColorMap(u8, colour, o.colormap);
  colour.setTo(cv::Scalar(128, 128, 128), nan_mask);

  const int bar_h = 14, text_h = 22, pad = 4;
  const int W = std::max(colour.cols, 160);
  const int rows_of_text = o.label.empty() ? 1 : 2;
  cv::Mat canvas(colour.rows + bar_h + rows_of_text * text_h + 2 * pad, W, CV_8UC3, cv::Scalar(255, 255, 255));
  colour.copyTo(canvas(cv::Rect(0, 0, colour.cols, colour.rows)));
  cv::Mat ramp(1, W, CV_8U);
  for (int x = 0; x < W; ++x) ramp.at<uchar>(0, x) = static_cast<uchar>(std::lround(255.0 * x / std::max(1, W - 1)));
  cv::Mat ramp_colour;
  cv::applyColorMap(ramp, ramp_colour, o.colormap);
  cv::resize(ramp_colour, ramp_colour, cv::Size(W, bar_h), 0, 0, cv::INTER_NEAREST);
  ramp_colour.copyTo(canvas(cv::Rect(0, colour.rows + pad, W, bar_h)));
  const int baseline_y = colour.rows + pad + bar_h + text_h - 6;
  const double scale = 0.4;
  const std::string lo_s = fmt(lo), hi_s = fmt(hi);
  int base = 0;
  const cv::Size hi_size = cv::getTextSize(hi_s, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base);
  cv::putText(canvas, lo_s, {2, baseline_y}, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(canvas, hi_s, {W - hi_size.width - 2, baseline_y}, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0),
              1, cv::LINE_AA);
  if (!o.label.empty()) {
    const cv::Size ls = cv::getTextSize(o.label, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base);
    cv::putText(canvas, o.label, {(W - ls.width) / 2, baseline_y + text_h}, cv::FONT_HERSHEY_SIMPLEX, scale,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  write_encoded(path, canvas, ".png");
  return {lo, hi};
}

}  // namespace hsure::fpp
