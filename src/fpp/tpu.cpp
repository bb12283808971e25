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
  check(F.back() > 0 && F.back() <= 1.0 + 1e-9,
        "TPU needs its coarsest phase to have at most one period over the field (fringe count <= 1)");
}

// The size the wrapped phases share, once each is checked to be CV_32F of it.
cv::Size phase_map_size(const std::vector<cv::Mat>& wrapped) {
  check(!wrapped.empty(), "TPU needs at least one wrapped phase");
  const cv::Size size = wrapped[0].size();
  for (const auto& w : wrapped)
    check(w.type() == CV_32F && w.size() == size, "TPU wrapped phases must be CV_32F maps of one size");
  return size;
}
}  // namespace

double unwrap_error_bound(const FringeSet& set) {
  const UnwrapChain c = set.unwrap_chain();
  const auto carried = [&](std::size_t m) {
    double s = 0;
    for (double w : c.weights[m]) s += std::abs(w);
    return s;
  };
  double worst = carried(c.counts.size() - 1);  // a single frequency: its own error must stay below pi
  for (std::size_t m = 0; m + 1 < c.counts.size(); ++m)
    worst = std::max(worst, (c.counts[m] / c.counts[m + 1]) * carried(m + 1) + carried(m));
  return M_PI / worst;
}

cv::Mat order_error_probability(const std::vector<cv::Mat>& s2_phi, const FringeSet& set) {
  const UnwrapChain c = set.unwrap_chain();
  const std::size_t n = c.counts.size();
  check(s2_phi.size() == n && !s2_phi.empty(), "order_error_probability needs one variance map per frequency");
  cv::Mat ok(s2_phi[0].size(), CV_32F, cv::Scalar(1.0f));
  for (std::size_t m = 0; m + 1 < n; ++m) {
    const double ratio = c.counts[m] / c.counts[m + 1];
    std::vector<double> a2(n);  // squared coefficient of each frequency's error in this step's error
    for (std::size_t i = 0; i < n; ++i) a2[i] = std::pow(ratio * c.weights[m + 1][i] - c.weights[m][i], 2);
    for (int y = 0; y < ok.rows; ++y)
      for (int x = 0; x < ok.cols; ++x) {
        double v = 0;
        for (std::size_t i = 0; i < n; ++i)
          if (a2[i] != 0) v += a2[i] * s2_phi[i].at<float>(y, x);
        const double p = v > 0 ? std::erfc(M_PI / std::sqrt(2.0 * v)) : 0.0;
        ok.at<float>(y, x) *= static_cast<float>(1.0 - p);
      }
  }
  return 1.0 - ok;
}

TpuResult tpu(const std::vector<cv::Mat>& wrapped, const std::vector<double>& F, const cv::Mat& mask) {
  check_counts(F);
  check(wrapped.size() == F.size(), "TPU got " + std::to_string(wrapped.size()) + " wrapped phases for " +
                                        std::to_string(F.size()) + " fringe counts");
  const cv::Size size = phase_map_size(wrapped);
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
        // A coarsest phase of fewer than one period leaves (2 pi C, 2 pi)
        // unused: its upper half is read as a small negative phase, noise
        // at the field's start (C = 1: no margin, nothing changes).
        if (Phi > M_PI * (1 + F[n - 1])) Phi -= two_pi;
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

TpuResult unwrap(const FringeSet& set, const std::vector<cv::Mat>& wrapped, const cv::Mat& mask) {
  check(wrapped.size() == set.num_frequencies(), "unwrapping got " + std::to_string(wrapped.size()) +
                                                     " wrapped phases for " + std::to_string(set.num_frequencies()) +
                                                     " frequencies");
  if (set.unwrapping == Unwrapping::Hierarchical) return tpu(wrapped, set.fringe_counts, mask);
  const UnwrapChain c = set.unwrap_chain();
  const std::size_t n = wrapped.size();
  const cv::Size size = phase_map_size(wrapped);
  // The beat phases, wrapped to [0, 2 pi) (NaN where any phase is).
  std::vector<cv::Mat> chain{wrapped[0]};
  for (std::size_t m = 1; m < n; ++m) {
    cv::Mat psi(size, CV_32F);
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x) {
        double v = 0;
        for (std::size_t i = 0; i <= m; ++i) v += c.weights[m][i] * wrapped[i].at<float>(y, x);
        v = std::fmod(v, 2 * M_PI);
        psi.at<float>(y, x) = static_cast<float>(v < 0 ? v + 2 * M_PI : v);
      }
    chain.push_back(psi);
  }
  TpuResult climbed = tpu(chain, c.counts, mask);
  TpuResult r;
  r.valid = climbed.valid;
  r.absolute.push_back(climbed.absolute[0]);
  r.order.push_back(climbed.order[0]);
  for (std::size_t i = 1; i < n; ++i) {
    cv::Mat abs(size, CV_32F), order(size, CV_32S);
    const double ratio = set.fringe_counts[i] / set.fringe_counts[0];
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x) {
        if (!r.valid.at<uchar>(y, x)) {
          abs.at<float>(y, x) = std::numeric_limits<float>::quiet_NaN();
          order.at<int>(y, x) = -1;
          continue;
        }
        const double phi = wrapped[i].at<float>(y, x);
        const double k = std::round((ratio * climbed.absolute[0].at<float>(y, x) - phi) / (2 * M_PI));
        abs.at<float>(y, x) = static_cast<float>(phi + 2 * M_PI * k);
        order.at<int>(y, x) = static_cast<int>(k);
      }
    r.absolute.push_back(abs);
    r.order.push_back(order);
  }
  return r;
}

}  // namespace hsure::fpp
