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

// The recalibration of a phase variance (docs/metrics.md): the raw s2_phi of
// a pixel is multiplied by c(s2_phi), which may depend on s2_phi itself
// because a network's variance is often too wide where it is small and too
// narrow where it is large. log c is piecewise linear in log s2_phi between
// the knots and constant beyond them; one knot is one scale for every pixel,
// no knot the identity. hsure-eval fits it (eval::fit_variance_map) so that
// c(s2) s2 never decreases in s2: the recalibration keeps the order of the
// pixels' uncertainties.
struct VarianceMap {
  std::vector<double> s2_phi;  // knots: raw phase variances, strictly increasing
  std::vector<double> scale;   // c at each knot, positive and finite

  // Throws Error naming what is wrong (sizes, order, non-positive values).
  void Check() const;
  double scale_at(double s2_phi_raw) const;
  bool identity() const { return s2_phi.empty(); }
};

}  // namespace hsure::fpp
