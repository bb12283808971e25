#include "fpp/tpu.h"

#include <cmath>
#include <limits>

#include "util/error.h"

namespace hsure::fpp {

namespace {
void check_counts(const std::vector<double>& F) {
  check(!F.empty(), "TPU needs at least one frequency");
  for (std::size_t i = 1; i < F.size(); ++i)
    check(F[i] < F[i - 1], "TPU fringe counts must decrease from high to low frequency");
  check(F.back() == 1.0, "TPU needs the lowest frequency to have one period over the field (fringe count 1)");
}
}  // namespace

double tpu_error_bound(const std::vector<double>& F) {
  check_counts(F);
  double ratio = 0;
  for (std::size_t i = 0; i + 1 < F.size(); ++i) ratio = std::max(ratio, F[i] / F[i + 1]);
  return M_PI / (ratio + 1.0);
}

TpuResult tpu(const std::vector<cv::Mat>& wrapped, const std::vector<double>& F, const cv::Mat& mask) {
  check_counts(F);
  check(wrapped.size() == F.size(), "TPU got " + std::to_string(wrapped.size()) + " wrapped phases for " +
                                        std::to_string(F.size()) + " fringe counts");
  const cv::Size size = wrapped[0].size();
  for (const auto& w : wrapped)
    check(w.type() == CV_32F && w.size() == size, "TPU wrapped phases must be CV_32F maps of one size");
  check(mask.empty() || (mask.type() == CV_8U && mask.size() == size), "TPU mask must be CV_8U of the phase size");
  const std::size_t n = F.size();
  TpuResult r;
  r.valid = cv::Mat(size, CV_8U);
  for (std::size_t i = 0; i < n; ++i) {
    r.absolute.emplace_back(size, CV_32F);
    r.order.emplace_back(size, CV_32S);
  }
  const double two_pi = 2.0 * M_PI, nan = std::numeric_limits<double>::quiet_NaN();
  cv::parallel_for_(cv::Range(0, size.height), [&](const cv::Range& range) {
    std::vector<double> phi(n);
    for (int y = range.start; y < range.end; ++y)
      for (int x = 0; x < size.width; ++x) {
        bool ok = mask.empty() || mask.at<uchar>(y, x) != 0;
        for (std::size_t i = 0; i < n && ok; ++i) {
          phi[i] = wrapped[i].at<float>(y, x);
          ok = std::isfinite(phi[i]);
        }
        r.valid.at<uchar>(y, x) = ok ? 255 : 0;
        if (!ok) {
          for (std::size_t i = 0; i < n; ++i) {
            r.absolute[i].at<float>(y, x) = static_cast<float>(nan);
            r.order[i].at<int>(y, x) = -1;
          }
          continue;
        }
        double Phi = std::fmod(phi[n - 1], two_pi);
        if (Phi < 0) Phi += two_pi;
        r.absolute[n - 1].at<float>(y, x) = static_cast<float>(Phi);
        r.order[n - 1].at<int>(y, x) = 0;
        for (std::size_t j = n - 1; j-- > 0;) {
          const double k = std::round(((F[j] / F[j + 1]) * Phi - phi[j]) / two_pi);
          Phi = phi[j] + two_pi * k;
          r.absolute[j].at<float>(y, x) = static_cast<float>(Phi);
          r.order[j].at<int>(y, x) = static_cast<int>(k);
        }
      }
  });
  return r;
}

}  // namespace hsure::fpp
