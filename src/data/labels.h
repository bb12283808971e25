#pragma once
// From raw frames (simulated sensor frames or real captures) to the network's
// input and learning targets, one code path for both so that a real capture
// and a simulated one are labelled identically (docs/method.md sections 3-5):
// ROI crop, INTER_AREA downsampling, PSP, normalised targets, TPU,
// triangulation and the composite mask.
#include <opencv2/core.hpp>
#include <vector>

#include "fpp/calibration.h"
#include "fpp/pattern.h"

namespace hsure::data {

struct Preprocess {
  cv::Rect crop;    // empty: the whole frame
  cv::Size output;  // size after INTER_AREA downsampling
  void Check(cv::Size frame) const;
  cv::Mat apply(const cv::Mat& frame) const;  // -> CV_32F
  // The article's camera: centre square crop of the frame, then `output`.
  static Preprocess CentreSquare(cv::Size frame, cv::Size output);
};

struct LabelOptions {
  double full_scale = 255.0;          // a saturated pixel of the raw frames
  double amplitude_threshold = 0.03;  // modulation / full_scale, every frequency
  double min_height_mm = -3.0, max_height_mm = 15.0;
  // Throws for a non-finite or non-positive full_scale, a threshold outside
  // [0, 1) or an empty height range; `where` names the source in the message.
  void Check(const std::string& where) const;
};

struct SceneLabels {
  cv::Mat hfcf;                                     // CV_8U network input (x 255 / full_scale)
  std::vector<cv::Mat> n_star, d_star, modulation;  // per frequency, CV_32F; modulation / full_scale
  std::vector<cv::Mat> phase_psp;                   // absolute phase from PSP + TPU, NaN where invalid
  cv::Mat height_psp_mm;                            // triangulated from the highest frequency, NaN where invalid
  cv::Mat mask;                                     // CV_8U composite mask, 1 valid / 0
};

SceneLabels make_labels(const cv::Mat& hfcf_raw, const std::vector<std::vector<cv::Mat>>& psp_raw,
                        const Preprocess& pre, const fpp::FringeSet& fringes, const fpp::Calibration& calib,
                        const LabelOptions& options);

}  // namespace hsure::data
