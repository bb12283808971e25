#include "fpp/psp.h"

#include <cmath>

#include "util/error.h"

namespace hsure::fpp {

PspResult psp(const std::vector<cv::Mat>& frames, double full_scale) {
  const int M = static_cast<int>(frames.size());
  check(M >= 3, "phase shifting needs at least 3 frames, got " + std::to_string(M));
  check(full_scale > 0, "full_scale must be positive");
  const cv::Size size = frames[0].size();
  cv::Mat N = cv::Mat::zeros(size, CV_64F), D = cv::Mat::zeros(size, CV_64F), f;
  for (int m = 0; m < M; ++m) {
    check(!frames[m].empty() && frames[m].channels() == 1,
          "PSP frame " + std::to_string(m) + " must be a single-channel image");
    check(frames[m].size() == size, "PSP frame " + std::to_string(m) + " is " + std::to_string(frames[m].cols) + "x" +
                                        std::to_string(frames[m].rows) + " but frame 0 is " +
                                        std::to_string(size.width) + "x" + std::to_string(size.height));
    frames[m].convertTo(f, CV_64F);
    check(cv::checkRange(f), "PSP frame " + std::to_string(m) + " contains NaN or infinite values");
    const double delta = 2.0 * M_PI * m / M;
    cv::scaleAdd(f, std::sin(delta), N, N);
    cv::scaleAdd(f, std::cos(delta), D, D);
  }
  PspResult r;
  cv::Mat phase(size, CV_64F), mag;
  for (int y = 0; y < size.height; ++y) {
    const double* n = N.ptr<double>(y);
    const double* d = D.ptr<double>(y);
    double* p = phase.ptr<double>(y);
    for (int x = 0; x < size.width; ++x) p[x] = std::atan2(n[x], d[x]);
  }
  cv::magnitude(N, D, mag);
  N.convertTo(r.N, CV_32F);
  D.convertTo(r.D, CV_32F);
  phase.convertTo(r.phase, CV_32F);
  mag.convertTo(r.modulation, CV_32F, 2.0 / M);
  N.convertTo(r.n_star, CV_32F, 2.0 / (M * full_scale));
  D.convertTo(r.d_star, CV_32F, 2.0 / (M * full_scale));
  return r;
}

std::vector<PspResult> psp_all(const std::vector<std::vector<cv::Mat>>& frames_per_frequency, double full_scale) {
  std::vector<PspResult> out;
  out.reserve(frames_per_frequency.size());
  for (const auto& frames : frames_per_frequency) out.push_back(psp(frames, full_scale));
  return out;
}

cv::Mat amplitude_mask(const PspResult& r, double threshold, double full_scale) {
  cv::Mat mask;
  cv::compare(r.modulation, threshold * full_scale, mask, cv::CMP_GE);
  return mask;
}

}  // namespace hsure::fpp
