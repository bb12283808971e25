#pragma once
// Accuracy and uncertainty-quality metrics (docs/metrics.md gives each
// definition and its source). Plain vectors in, numbers out: no torch, no
// OpenCV. Residuals are signed (prediction - truth); wrap phase residuals to
// (-pi, pi] before calling.
#include <nlohmann/json.hpp>
#include <vector>

#include "fpp/uncertainty.h"

namespace hsure::eval {

// A number for a report: null where it is not finite (an empty set's mean,
// an AUROC without events), as JSON has no NaN.
nlohmann::json finite_or_null(double v);

double pearson(const std::vector<double>& x, const std::vector<double>& y);
// Pearson correlation of the ranks, ties given their average rank.
double spearman(const std::vector<double>& x, const std::vector<double>& y);

struct UncertaintyOptions {
  int ence_bins = 10;             // equal-count sigma bins
  int calibration_levels = 19;    // centred intervals at p = 0.05, 0.10, ..., 0.95
  int sparsification_steps = 20;  // fractions removed: 0, 1/20, ..., 19/20
};

struct UncertaintyMetrics {
  std::size_t n = 0;
  double pearson = 0, spearman = 0;  // of sigma with |residual|
  double nll = 0;                    // mean Gaussian NLL, 0.5 log(2 pi s2) + r^2 / (2 s2)
  double coverage_1sigma = 0, coverage_2sigma = 0;
  double mace = 0;                 // mean |observed - expected| over the levels
  double miscalibration_area = 0;  // integral of |observed(p) - p| over p in [0, 1]
  double ence = 0;
  std::vector<double> levels, observed;                   // reliability diagram
  std::vector<double> fractions, sparsification, oracle;  // normalised MAE after removing a fraction
  double ause = 0;                                        // area between the two curves
  nlohmann::json to_json() const;
};

UncertaintyMetrics uncertainty_metrics(const std::vector<double>& residual, const std::vector<double>& sigma,
                                       const UncertaintyOptions& options = {});

// How well a predicted probability foretells an event (hsure-infer's
// p_order_error against the fringe-order errors that happened): the observed
// rate beside the mean predicted probability (equal when the probabilities
// are right on average); the Brier score mean((p - y)^2); AUROC, the chance
// that a pixel with the event has the higher p than one without, ties
// counting one half (Mann-Whitney; NaN when either class is empty); and what
// flagging the pixels with p > threshold does: the share flagged, the share
// of flagged pixels that had the event (precision; NaN when none is
// flagged), the share of events flagged (recall; NaN without events) and
// the event rate among the pixels left (NaN when every pixel is flagged).
struct EventProbabilityMetrics {
  std::size_t n = 0, events = 0;
  double observed_rate = 0, mean_probability = 0, brier = 0, auroc = 0;
  double threshold = 0.5, flagged = 0, precision = 0, recall = 0, unflagged_rate = 0;
  nlohmann::json to_json() const;
};

EventProbabilityMetrics event_probability_metrics(const std::vector<double>& probability,
                                                  const std::vector<bool>& event, double threshold = 0.5);

// Recalibration of centred intervals (the isotonic recalibration of
// Kuleshov et al., ICML 2018, for the symmetric intervals we report): from a
// calibration set, the empirical quantiles of z = |residual| / sigma. An
// interval of nominal probability p is then +- multiplier(p) sigma, where a
// Gaussian sigma would use +- Phi^-1((1 + p) / 2) sigma. Unlike one variance
// scale it fits every level at once, heavy tails included; it is monotone in
// p by construction.
struct IntervalRecalibration {
  std::vector<double> levels;  // increasing, in (0, 1)
  std::vector<double> z;       // the empirical quantile of |r| / sigma at each level

  static IntervalRecalibration Fit(const std::vector<double>& residual, const std::vector<double>& sigma,
                                   int levels = 99);
  // Half-width of the interval of probability p in units of sigma (linear
  // between the fitted levels; p outside them takes the nearest level's).
  double multiplier(double p) const;
  nlohmann::json to_json() const;
  static IntervalRecalibration FromJson(const nlohmann::json& j);
};

// Fraction of |residual| <= recal.multiplier(p) sigma.
double recalibrated_coverage(const IntervalRecalibration& recal, const std::vector<double>& residual,
                             const std::vector<double>& sigma, double p);

// The recalibrated intervals' coverage at 1 and 2 sigma and their MACE over
// the levels of `options` (as uncertainty_metrics computes them for a
// Gaussian sigma): {coverage_1sigma, coverage_2sigma, mace}.
nlohmann::json recalibrated_interval_metrics(const IntervalRecalibration& recal, const std::vector<double>& residual,
                                             const std::vector<double>& sigma, const UncertaintyOptions& options = {});

// The mean square of a zero-mean normal error of variance s2 once wrapped to
// (-pi, pi] (the wrapped normal): s2 while s2 << 1, tending to pi^2 / 3, a
// uniform phase, as s2 grows. A wrapped phase residual cannot have a larger
// mean square, so a phase variance is judged against wrapped residuals
// through this moment (a Gaussian sigma of 2 rad would otherwise predict a
// mean square of 4 where at most 3.3 is possible). Exact to rounding: the
// images of the normal density within (-pi, pi] for s2 < 1, its Fourier
// series, pi^2/3 + 4 sum_k (-1)^k exp(-k^2 s2 / 2) / k^2, above.
double wrapped_second_moment(double s2);

// The variance scale c that calibrates phase variances s2 on average against
// wrapped residuals: mean(wrapped_second_moment(c s2)) = mean(r^2), which is
// mean(r^2) / mean(s2) while every c s2 << 1. This is the calibration that
// ENCE judges (the mean variance equal to the mean squared error), not the
// Gaussian maximum likelihood mean(r^2 / s2): with heavy-tailed residuals
// the two differ, and ENCE is what a user reads off a bin of sigma
// (docs/accuracy.md measures both). When the residuals are as large as a
// uniform phase's (mean square >= pi^2/3), no scale reaches them: the result
// is then the first power-of-two multiple of the linear fit at which every
// c s2 >= 200, i.e. every variance says "uniform phase".
double fit_variance_scale(const std::vector<double>& residual, const std::vector<double>& s2);

// A variance scale that depends on the variance (fpp::VarianceMap): the
// pixels sorted by s2 and cut into `bins` bins of equal count; per bin the
// scale of fit_variance_scale, its knot at the bin's mean s2; then, where the
// calibrated variance c s2 would fall from one bin's last knot to the next
// bin's first, the two are pooled and refitted as one (pool adjacent
// violators, the isotonic regression of Kuleshov et al., ICML 2018, applied to
// the variance). One bin gives fit_variance_scale's one scale. A bin whose
// residuals are all zero is pooled with its neighbour.
fpp::VarianceMap fit_variance_map(const std::vector<double>& residual, const std::vector<double>& s2, int bins);

// The maximum-likelihood fit of fpp::HeightStepModel to phase residuals r
// with raw variances s2 at height steps g (fpp::height_step_mm): g0_mm is the
// median of g (their mean where the median is 0), and (a, b, c) minimise
// mean(r^2 exp(-t) + t), t = a + b log s2 + c log(g + g0_mm): the Gaussian
// NLL of r under the variance exp(t), up to constants. It is convex in
// (a, b, c), so Newton steps with a backtracking line search reach its
// minimum. Where every g is the same, c is not identifiable: c = 0 and only
// (a, b) are fitted. Throws Error on mismatched sizes, a non-positive
// variance, a negative step or residuals that are all zero.
fpp::HeightStepModel fit_height_step_model(const std::vector<double>& residual, const std::vector<double>& s2,
                                           const std::vector<double>& step_mm);

// Inverse of the standard normal CDF (Acklam's rational approximation refined by one Halley step).
double normal_quantile(double p);

}  // namespace hsure::eval
