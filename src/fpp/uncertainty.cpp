#include "fpp/uncertainty.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

#include "util/error.h"

namespace hsure::fpp {

namespace {
bool same_layout(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.dims == b.dims && std::equal(a.size.p, a.size.p + a.dims, b.size.p);
}
}  // namespace

EnsembleWeights parse_ensemble_weights(const std::string& name) {
  if (name == "equal") return EnsembleWeights::kEqual;
  if (name == "precision") return EnsembleWeights::kPrecision;
  throw Error("ensemble weights must be equal or precision, got '" + name + "'");
}

std::string to_string(EnsembleWeights weights) { return weights == EnsembleWeights::kEqual ? "equal" : "precision"; }

EnsembleStats ensemble(const std::vector<cv::Mat>& mu, const std::vector<cv::Mat>& log_s2, EnsembleWeights weights) {
  check(!mu.empty(), "the ensemble needs at least one snapshot");
  check(mu.size() == log_s2.size(), "the ensemble got " + std::to_string(mu.size()) + " means but " +
                                        std::to_string(log_s2.size()) + " log-variances");
  for (std::size_t t = 0; t < mu.size(); ++t)
    check(same_layout(mu[t], mu[0]) && same_layout(log_s2[t], mu[0]) &&
              (mu[0].depth() == CV_32F || mu[0].depth() == CV_64F),
          "snapshot " + std::to_string(t) + " outputs differ in shape or type from snapshot 0 (float32/64 required)");
  EnsembleStats s;
  s.mean = cv::Mat::zeros(mu[0].dims, mu[0].size.p, mu[0].type());
  s.s2_data = s.mean.clone();
  s.s2_model = s.mean.clone();
  cv::Mat tmp;
  if (weights == EnsembleWeights::kEqual) {
    const double inv_t = 1.0 / static_cast<double>(mu.size());
    for (std::size_t t = 0; t < mu.size(); ++t) {
      cv::scaleAdd(mu[t], inv_t, s.mean, s.mean);
      cv::exp(log_s2[t], tmp);
      cv::scaleAdd(tmp, inv_t, s.s2_data, s.s2_data);
    }
    for (const auto& m : mu) {
      cv::subtract(m, s.mean, tmp);
      cv::multiply(tmp, tmp, tmp);
      cv::scaleAdd(tmp, inv_t, s.s2_model, s.s2_model);
    }
  } else {
    // w[t] = exp(min_t log_s2 - log_s2_t) / sum: the precisions relative to
    // the largest, in (0, 1], so that they neither overflow nor vanish
    // together (the baseline's log_s2 of -1e30 would give 1 / s2 = infinity).
    std::vector<cv::Mat> w(mu.size());
    cv::Mat lowest = log_s2[0].clone(), sum = s.mean.clone();
    for (std::size_t t = 1; t < mu.size(); ++t) cv::min(lowest, log_s2[t], lowest);
    for (std::size_t t = 0; t < mu.size(); ++t) {
      cv::subtract(lowest, log_s2[t], w[t]);
      cv::exp(w[t], w[t]);
      cv::add(sum, w[t], sum);
    }
    for (std::size_t t = 0; t < mu.size(); ++t) {
      cv::divide(w[t], sum, w[t]);
      cv::multiply(mu[t], w[t], tmp);
      cv::add(s.mean, tmp, s.mean);
      cv::exp(log_s2[t], tmp);
      cv::multiply(tmp, w[t], tmp);
      cv::add(s.s2_data, tmp, s.s2_data);
    }
    for (std::size_t t = 0; t < mu.size(); ++t) {
      cv::subtract(mu[t], s.mean, tmp);
      cv::multiply(tmp, tmp, tmp);
      cv::multiply(tmp, w[t], tmp);
      cv::add(s.s2_model, tmp, s.s2_model);
    }
  }
  cv::add(s.s2_data, s.s2_model, s.s2_total);
  return s;
}

cv::Mat phase_variance(const cv::Mat& N, const cv::Mat& D, const cv::Mat& s2_N, const cv::Mat& s2_D, double eps) {
  check(
      same_layout(N, D) && same_layout(N, s2_N) && same_layout(N, s2_D) && (N.depth() == CV_32F || N.depth() == CV_64F),
      "phase_variance inputs must share one shape and a float type");
  check(eps > 0, "phase_variance eps must be a small positive number");
  cv::Mat N2, D2, num, tmp, den;
  cv::multiply(N, N, N2);
  cv::multiply(D, D, D2);
  cv::multiply(D2, s2_N, num);
  cv::multiply(N2, s2_D, tmp);
  num += tmp;
  cv::add(N2, D2, den);
  den += eps;
  cv::multiply(den, den, den);
  cv::Mat out;
  cv::divide(num, den, out);
  return out;
}

void VarianceMap::Check() const {
  check(s2_phi.size() == scale.size(), "a variance map needs one scale per knot (" + std::to_string(s2_phi.size()) +
                                           " knots, " + std::to_string(scale.size()) + " scales)");
  for (std::size_t k = 0; k < s2_phi.size(); ++k) {
    check(std::isfinite(s2_phi[k]) && s2_phi[k] > 0 && (k == 0 || s2_phi[k] > s2_phi[k - 1]),
          "a variance map's knots must be positive, finite and strictly increasing (knot " + std::to_string(k) + ")");
    check(std::isfinite(scale[k]) && scale[k] > 0, "a variance map's scales must be positive and finite (scale " +
                                                       std::to_string(k) + " is " + std::to_string(scale[k]) + ")");
  }
}

double VarianceMap::scale_at(double s2_phi_raw) const {
  if (s2_phi.empty()) return 1.0;
  if (!(s2_phi_raw > s2_phi.front())) return scale.front();  // NaN and zero included
  if (s2_phi_raw >= s2_phi.back()) return scale.back();
  const std::size_t k = std::upper_bound(s2_phi.begin(), s2_phi.end(), s2_phi_raw) - s2_phi.begin();
  const double t = std::log(s2_phi_raw / s2_phi[k - 1]) / std::log(s2_phi[k] / s2_phi[k - 1]);
  return scale[k - 1] * std::pow(scale[k] / scale[k - 1], t);
}

void HeightStepModel::Check() const {
  check(std::isfinite(a) && std::isfinite(b) && std::isfinite(c),
        "a height-step model's coefficients a, b, c must be finite");
  check(std::isfinite(g0_mm) && g0_mm > 0,
        "a height-step model's g0_mm must be positive and finite, got " + std::to_string(g0_mm));
}

double HeightStepModel::apply(double s2_phi, double g_mm) const {
  if (identity() || !(s2_phi > 0) || !std::isfinite(s2_phi)) return s2_phi;
  const double t = a + b * std::log(s2_phi) + c * std::log(std::max(g_mm, 0.0) + g0_mm);
  return std::exp(std::clamp(t, std::log(1e-30), std::log(1e4)));
}

cv::Mat height_step_mm(const cv::Mat& height_mm, const cv::Mat& mask, int window) {
  check(height_mm.type() == CV_32F && mask.type() == CV_8U && height_mm.size() == mask.size() && height_mm.dims == 2,
        "height_step_mm needs a float32 height map and an 8-bit mask of the same size");
  check(window >= 1 && window % 2 == 1, "height_step_mm needs an odd window, got " + std::to_string(window));
  cv::Mat step = cv::Mat::zeros(height_mm.size(), CV_32F);
  const auto pair = [&](int y0, int x0, int y1, int x1) {
    if (!mask.at<uchar>(y0, x0) || !mask.at<uchar>(y1, x1)) return;
    const float d = std::abs(height_mm.at<float>(y0, x0) - height_mm.at<float>(y1, x1));
    if (!std::isfinite(d)) return;
    step.at<float>(y0, x0) = std::max(step.at<float>(y0, x0), d);
    step.at<float>(y1, x1) = std::max(step.at<float>(y1, x1), d);
  };
  for (int y = 0; y < step.rows; ++y)
    for (int x = 0; x < step.cols; ++x) {
      if (x + 1 < step.cols) pair(y, x, y, x + 1);
      if (y + 1 < step.rows) pair(y, x, y + 1, x);
    }
  // The maximum over the window; outside the image contributes nothing.
  cv::Mat out;
  cv::dilate(step, out, cv::getStructuringElement(cv::MORPH_RECT, {window, window}));
  return out;
}

}  // namespace hsure::fpp
