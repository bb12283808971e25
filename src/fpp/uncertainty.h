#pragma once
// Snapshot-ensemble statistics and first-order phase-variance propagation
// (docs/method.md section 9). Every function is element-wise over cv::Mat of any
// shape (2D maps or n-dimensional stacks of images), float32 or float64.
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace hsure::fpp {

struct EnsembleStats {
  cv::Mat mean;      // mu_bar = sum_t w_t mu_t
  cv::Mat s2_data;   // sum_t w_t exp(log_s2_t)
  cv::Mat s2_model;  // sum_t w_t (mu_t - mu_bar)^2
  cv::Mat s2_total;  // s2_data + s2_model
};

// How the snapshots' outputs are weighted, per pixel (weights summing to 1):
//   kEqual      w_t = 1 / T, the article's ensemble (docs/method.md section 9)
//   kPrecision  w_t proportional to 1 / s2_t, the snapshot's own predicted
//               precision: where one snapshot is unsure of a pixel (an edge it
//               blurs), the others decide it. The statistics are those of the
//               mixture with these weights, so that the total variance stays
//               the mixture's variance. Equal variances give equal weights
//               (the 2-output baseline, which has none, is weighted equally).
enum class EnsembleWeights { kEqual, kPrecision };
// "equal" or "precision"; throws Error naming the accepted values otherwise.
EnsembleWeights parse_ensemble_weights(const std::string& name);
std::string to_string(EnsembleWeights weights);

// mu and log_s2: T >= 1 snapshot outputs of identical shape and type.
EnsembleStats ensemble(const std::vector<cv::Mat>& mu, const std::vector<cv::Mat>& log_s2,
                       EnsembleWeights weights = EnsembleWeights::kEqual);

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

// The height-step term of the recalibration (docs/metrics.md): a network's
// phase errors gather at depth discontinuities and steep flanks, which its
// own variance head follows only in part, so the recalibration lets the
// variance depend on how much the measured height steps near the pixel:
//
//     log s2_phi' = a + b log s2_phi + c log(g + g0_mm)
//
// with g = height_step_mm(...) at the pixel and g0_mm the median g of the
// pixels it was fitted on (so the unit of g drops out: a moves instead).
// hsure-eval fits (a, b, c) by maximum likelihood (eval::fit_height_step_model)
// before the variance map, which then maps s2_phi'. a = 0, b = 1, c = 0 is
// the identity.
struct HeightStepModel {
  double a = 0, b = 1, c = 0, g0_mm = 1;

  // Throws Error naming what is wrong (a non-finite coefficient, g0_mm <= 0).
  void Check() const;
  bool identity() const { return a == 0 && b == 1 && c == 0; }
  // s2_phi' of a raw s2_phi at height step g_mm; a non-positive or
  // non-finite s2_phi is returned as it is. log s2_phi' is held within
  // [log 1e-30, log 1e4] so that a far extrapolation stays finite in float32.
  double apply(double s2_phi, double g_mm) const;
};

// One frequency's recalibration as hsure-infer applies it: the height-step
// model, then the variance map of the s2_phi it gives.
struct PhaseRecalibration {
  HeightStepModel height_step;
  VarianceMap map;

  bool identity() const { return height_step.identity() && map.identity(); }
  // The recalibrated s2_phi of a raw s2_phi at height step g_mm.
  double apply(double s2_phi, double g_mm) const {
    const double v = height_step.apply(s2_phi, g_mm);
    return v * map.scale_at(v);
  }
};

// The window of height_step_mm: 5 x 5 pixels, two pixels either side (on
// the benchmark 3 x 3 and 7 x 7 give a Spearman and an ENCE within 0.01 of
// it, docs/accuracy.md).
constexpr int kHeightStepWindow = 5;

// g: per pixel the largest |height difference| between two 4-neighbours
// that are both in `mask`, over the window x window neighbourhood of the
// pixel (0 where the neighbourhood holds no such pair). height_mm CV_32F,
// mask CV_8U of the same size; window odd and >= 1.
cv::Mat height_step_mm(const cv::Mat& height_mm, const cv::Mat& mask, int window = kHeightStepWindow);

}  // namespace hsure::fpp
