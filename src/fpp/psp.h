#pragma once
// M-step phase shifting (docs/method.md section 4): frames I_m = A + B cos(phi - 2 pi m / M).
#include <opencv2/core.hpp>
#include <vector>

namespace hsure::fpp {

struct PspResult {
  cv::Mat N;           // sum_m I_m sin(delta_m) = (M B / 2) sin phi, CV_32F
  cv::Mat D;           // sum_m I_m cos(delta_m) = (M B / 2) cos phi
  cv::Mat phase;       // wrapped phase atan2(N, D) in (-pi, pi]
  cv::Mat modulation;  // B = 2 sqrt(N^2 + D^2) / M, in input intensity units
  cv::Mat n_star;      // learning targets N* = 2 N / (M full_scale) = (B / full_scale) sin phi
  cv::Mat d_star;      // D* = 2 D / (M full_scale)
};

// frames: M >= 3 single-channel images of one size (CV_8U, CV_16U or CV_32F;
// float frames must be finite). full_scale is the intensity of a saturated
// pixel (255 for 8-bit frames), so that the targets do not depend on M or bit depth.
PspResult psp(const std::vector<cv::Mat>& frames, double full_scale = 255.0);

// One result per frequency, for any number of frequencies.
std::vector<PspResult> psp_all(const std::vector<std::vector<cv::Mat>>& frames_per_frequency,
                               double full_scale = 255.0);

// 255 where modulation / full_scale >= threshold, else 0 (CV_8U).
cv::Mat amplitude_mask(const PspResult& r, double threshold, double full_scale = 255.0);

}  // namespace hsure::fpp
