#pragma once
// Snapshot-ensemble statistics and first-order phase-variance propagation
// (docs/method.md section 9). Every function is element-wise over cv::Mat of any
// shape (2D maps or n-dimensional stacks of images), float32 or float64.
#include <opencv2/core.hpp>
#include <vector>

namespace hsure::fpp {

struct EnsembleStats {
  cv::Mat mean;      // mu_bar = (1/T) sum_t mu_t
  cv::Mat s2_data;   // (1/T) sum_t exp(log_s2_t)
  cv::Mat s2_model;  // (1/T) sum_t (mu_t - mu_bar)^2
  cv::Mat s2_total;  // s2_data + s2_model
};

// mu and log_s2: T >= 1 snapshot outputs of identical shape and type.
EnsembleStats ensemble(const std::vector<cv::Mat>& mu, const std::vector<cv::Mat>& log_s2);

constexpr double kPhaseVarianceEps = 1e-12;

// s2_phi = (D^2 s2_N + N^2 s2_D) / (N^2 + D^2 + eps)^2 at (N, D) = (mu_N, mu_D).
cv::Mat phase_variance(const cv::Mat& N, const cv::Mat& D, const cv::Mat& s2_N, const cv::Mat& s2_D,
                       double eps = kPhaseVarianceEps);

}  // namespace hsure::fpp
