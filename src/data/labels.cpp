#include "data/labels.h"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <limits>

#include "fpp/psp.h"
#include "fpp/tpu.h"
#include "fpp/triangulation.h"
#include "util/error.h"

namespace hsure::data {

void LabelOptions::Check(const std::string& where) const {
  check(std::isfinite(full_scale) && full_scale > 0,
        where + ": full_scale must be the frames' saturation value (> 0, e.g. 255 for 8-bit), got " +
            std::to_string(full_scale));
  check(std::isfinite(amplitude_threshold) && amplitude_threshold >= 0 && amplitude_threshold < 1,
        where + ": amplitude_threshold is a modulation / full_scale in [0, 1), got " +
            std::to_string(amplitude_threshold));
  check(std::isfinite(min_height_mm) && std::isfinite(max_height_mm) && min_height_mm < max_height_mm,
        where + ": valid_height_mm must be [min, max] with min < max");
}

void Preprocess::Check(cv::Size frame) const {
  const cv::Rect r = crop.empty() ? cv::Rect(0, 0, frame.width, frame.height) : crop;
  check(r.x >= 0 && r.y >= 0 && r.x + r.width <= frame.width && r.y + r.height <= frame.height,
        "ROI crop " + std::to_string(r.width) + "x" + std::to_string(r.height) + "+" + std::to_string(r.x) + "+" +
            std::to_string(r.y) + " does not fit the " + std::to_string(frame.width) + "x" +
            std::to_string(frame.height) + " frame");
  check(output.width > 0 && output.height > 0 && output.width <= r.width && output.height <= r.height,
        "the output size must be positive and no larger than the crop (INTER_AREA only downsamples)");
}

cv::Mat Preprocess::apply(const cv::Mat& frame) const {
  Check(frame.size());
  cv::Mat f;
  (crop.empty() ? frame : frame(crop)).convertTo(f, CV_32F);
  if (f.size() == output) return f;
  cv::Mat out;
  cv::resize(f, out, output, 0, 0, cv::INTER_AREA);
  return out;
}

Preprocess Preprocess::CentreSquare(cv::Size frame, cv::Size output) {
  const int side = std::min(frame.width, frame.height);
  return {cv::Rect((frame.width - side) / 2, (frame.height - side) / 2, side, side), output};
}

SceneLabels make_labels(const cv::Mat& hfcf_raw, const std::vector<std::vector<cv::Mat>>& psp_raw,
                        const Preprocess& pre, const fpp::FringeSet& fringes, const fpp::Calibration& calib,
                        const LabelOptions& o) {
  const std::size_t nf = fringes.num_frequencies();
  check(psp_raw.size() == nf, "got PSP frames for " + std::to_string(psp_raw.size()) +
                                  " frequencies, the fringe set has " + std::to_string(nf));
  check(pre.output == calib.camera.size, "the output size " + std::to_string(pre.output.width) + "x" +
                                             std::to_string(pre.output.height) +
                                             " differs from the calibrated camera resolution");
  SceneLabels L;
  pre.apply(hfcf_raw).convertTo(L.hfcf, CV_8U, 255.0 / o.full_scale);
  std::vector<cv::Mat> wrapped;
  cv::Mat amplitude_ok(pre.output, CV_8U, cv::Scalar(255));
  for (std::size_t i = 0; i < nf; ++i) {
    check(static_cast<int>(psp_raw[i].size()) == fringes.psp_steps[i],
          "frequency " + fpp::FringeSet::frequency_name(i, nf) + " has " + std::to_string(psp_raw[i].size()) +
              " PSP frames, the fringe set says " + std::to_string(fringes.psp_steps[i]));
    std::vector<cv::Mat> frames;
    for (const auto& f : psp_raw[i]) frames.push_back(pre.apply(f));
    const fpp::PspResult r = fpp::psp(frames, o.full_scale);
    L.n_star.push_back(r.n_star);
    L.d_star.push_back(r.d_star);
    cv::Mat m;
    r.modulation.convertTo(m, CV_32F, 1.0 / o.full_scale);
    L.modulation.push_back(m);
    wrapped.push_back(r.phase);
    cv::bitwise_and(amplitude_ok, fpp::amplitude_mask(r, o.amplitude_threshold, o.full_scale), amplitude_ok);
  }
  const fpp::TpuResult t = fpp::unwrap(fringes, wrapped, amplitude_ok);
  L.phase_psp = t.absolute;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  L.height_psp_mm = cv::Mat(pre.output, CV_32F, cv::Scalar(nan));
  L.mask = cv::Mat::zeros(pre.output, CV_8U);
  if (cv::countNonZero(t.valid) > 0) {
    const fpp::TriangulationResult tri = fpp::triangulate(calib, t.absolute[0], t.valid);
    L.height_psp_mm = tri.height_mm;
    for (int y = 0; y < pre.output.height; ++y)
      for (int x = 0; x < pre.output.width; ++x) {
        const float h = tri.height_mm.at<float>(y, x);
        L.mask.at<uchar>(y, x) = tri.valid.at<uchar>(y, x) && h >= o.min_height_mm && h <= o.max_height_mm;
      }
  }
  return L;
}

}  // namespace hsure::data
