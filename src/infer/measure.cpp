#include "infer/measure.h"

#include <chrono>
#include <cmath>
#include <limits>

#include "fpp/tpu.h"
#include "fpp/triangulation.h"
#include "fpp/uncertainty.h"
#include "util/error.h"

namespace hsure::infer {

namespace {

const float kNan = std::numeric_limits<float>::quiet_NaN();

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Unwraps, triangulates and masks; returns dh/dPhi of the highest
// frequency's absolute phase (empty where nothing triangulates), from which
// the caller propagates s2_phi into s_height_mm.
cv::Mat finish(FrameResult& r, const std::vector<cv::Mat>& amplitude, const fpp::FringeSet& fringes,
               const fpp::Calibration& calib, const MeasureOptions& o, StageTimes* times) {
  auto t0 = Clock::now();
  const cv::Size size = amplitude[0].size();
  cv::Mat amp_ok(size, CV_8U, cv::Scalar(255));
  std::vector<cv::Mat> wrapped;
  for (std::size_t i = 0; i < amplitude.size(); ++i) {
    if (i == 0 || o.amplitude_all_frequencies) {
      cv::Mat ok;
      cv::compare(amplitude[i], o.amplitude_threshold, ok, cv::CMP_GE);
      cv::bitwise_and(amp_ok, ok, amp_ok);
    }
    wrapped.push_back(r.freq[i].phase_wrapped);
  }
  const fpp::TpuResult t = fpp::unwrap(fringes, wrapped, amp_ok);
  r.phase_abs = t.absolute;
  r.order = t.order;
  if (times) times->unwrapping += since(t0);
  t0 = Clock::now();
  r.height_mm = cv::Mat(size, CV_32F, cv::Scalar(kNan));
  r.s_height_mm = cv::Mat(size, CV_32F, cv::Scalar(kNan));
  r.xyz = cv::Mat(size, CV_32FC3, cv::Scalar(kNan, kNan, kNan));
  r.mask_pred = cv::Mat::zeros(size, CV_8U);
  struct Stop {
    StageTimes* times;
    Clock::time_point t0;
    ~Stop() {
      if (times) times->triangulation += since(t0);
    }
  } stop{times, t0};
  if (cv::countNonZero(t.valid) == 0) return {};
  const fpp::TriangulationResult tri = fpp::triangulate(calib, t.absolute[0], t.valid);
  r.height_mm = tri.height_mm;
  r.xyz = tri.xyz;
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const float h = tri.height_mm.at<float>(y, x);
      r.mask_pred.at<uchar>(y, x) = tri.valid.at<uchar>(y, x) && h >= o.min_height_mm && h <= o.max_height_mm;
    }
  if (r.freq[0].s2_phi.empty()) return {};
  // dh/dPhi by a central difference of the triangulation.
  const double d = 1e-3;
  const fpp::TriangulationResult hi = fpp::triangulate(calib, t.absolute[0] + d, t.valid),
                                 lo = fpp::triangulate(calib, t.absolute[0] - d, t.valid);
  cv::Mat dh_dphi(size, CV_32F, cv::Scalar(kNan));
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x)
      if (tri.valid.at<uchar>(y, x))
        dh_dphi.at<float>(y, x) =
            static_cast<float>((hi.height_mm.at<float>(y, x) - lo.height_mm.at<float>(y, x)) / (2 * d));
  return dh_dphi;
}

// The recalibration of every frequency's variances (the height-step model
// on the measured height, then the variance map), scaling s2_total_n and
// s2_total_d with s2_phi: s2_phi is linear in them.
void recalibrate(FrameResult& r, const MeasureOptions& o) {
  cv::Mat step;
  for (std::size_t i = 0; i < r.freq.size() && i < o.recalibration.size(); ++i) {
    const fpp::PhaseRecalibration& recal = o.recalibration[i];
    if (recal.identity()) continue;
    // An identity model does not read the step: 0 stands in for it.
    if (step.empty() && !recal.height_step.identity()) step = fpp::height_step_mm(r.height_mm, r.mask_pred);
    FrequencyMaps& f = r.freq[i];
    for (int y = 0; y < f.s2_phi.rows; ++y)
      for (int x = 0; x < f.s2_phi.cols; ++x) {
        const double raw = f.s2_phi.at<float>(y, x);
        const double v = recal.apply(raw, step.empty() ? 0.0 : step.at<float>(y, x));
        if (!(raw > 0) || !std::isfinite(v)) continue;
        const auto c = static_cast<float>(v / raw);
        f.s2_phi.at<float>(y, x) = static_cast<float>(v);
        f.s2_total_n.at<float>(y, x) *= c;
        f.s2_total_d.at<float>(y, x) *= c;
      }
  }
}

}  // namespace

FrameResult measure_frame(const std::vector<std::vector<cv::Mat>>& mu_n, const std::vector<std::vector<cv::Mat>>& mu_d,
                          const std::vector<std::vector<cv::Mat>>& ls_n, const std::vector<std::vector<cv::Mat>>& ls_d,
                          const fpp::FringeSet& fringes, const fpp::Calibration& calib, const MeasureOptions& o,
                          StageTimes* times) {
  const auto t0 = Clock::now();
  const std::size_t nf = fringes.num_frequencies();
  check(mu_n.size() == nf && mu_d.size() == nf, "measure_frame needs outputs for every frequency");
  FrameResult r;
  std::vector<cv::Mat> amplitude;
  for (std::size_t i = 0; i < nf; ++i) {
    std::vector<cv::Mat> lsn = ls_n.empty() ? std::vector<cv::Mat>() : ls_n[i],
                         lsd = ls_d.empty() ? std::vector<cv::Mat>() : ls_d[i];
    if (lsn.empty()) {
      // The 2-output baseline has no data variance: exp(-1e30) = 0.
      for (const auto& m : mu_n[i]) {
        lsn.push_back(cv::Mat(m.size(), CV_32F, cv::Scalar(-1e30)));
        lsd.push_back(lsn.back());
      }
    }
    const fpp::EnsembleStats sn = fpp::ensemble(mu_n[i], lsn, o.ensemble_weights),
                             sd = fpp::ensemble(mu_d[i], lsd, o.ensemble_weights);
    FrequencyMaps f;
    f.mu_n = sn.mean;
    f.mu_d = sd.mean;
    f.s2_data_n = sn.s2_data;
    f.s2_data_d = sd.s2_data;
    f.s2_model_n = sn.s2_model;
    f.s2_model_d = sd.s2_model;
    f.s2_total_n = sn.s2_total;
    f.s2_total_d = sd.s2_total;
    f.s2_phi = fpp::phase_variance(f.mu_n, f.mu_d, f.s2_total_n, f.s2_total_d);
    f.phase_wrapped = cv::Mat(f.mu_n.size(), CV_32F);
    for (int y = 0; y < f.mu_n.rows; ++y)
      for (int x = 0; x < f.mu_n.cols; ++x)
        f.phase_wrapped.at<float>(y, x) = std::atan2(f.mu_n.at<float>(y, x), f.mu_d.at<float>(y, x));
    cv::Mat a;
    cv::magnitude(f.mu_n, f.mu_d, a);
    amplitude.push_back(a);
    r.freq.push_back(f);
  }
  if (times) times->uncertainty += since(t0);
  // The height first: the recalibration's height-step model reads it.
  const cv::Mat dh_dphi = finish(r, amplitude, fringes, calib, o, times);
  const auto t1 = Clock::now();
  recalibrate(r, o);
  std::vector<cv::Mat> s2_phi;
  for (const auto& f : r.freq) s2_phi.push_back(f.s2_phi);
  r.p_order_error = fpp::order_error_probability(s2_phi, fringes);
  if (!dh_dphi.empty()) {
    cv::Mat s_phi;
    cv::sqrt(r.freq[0].s2_phi, s_phi);
    r.s_height_mm = cv::abs(dh_dphi).mul(s_phi);  // NaN where dh_dphi is, as height_mm
  }
  if (times) times->uncertainty += since(t1);
  return r;
}

FrameResult measure_from_phases(const std::vector<cv::Mat>& wrapped, const std::vector<cv::Mat>& amplitude,
                                const fpp::FringeSet& fringes, const fpp::Calibration& calib, const MeasureOptions& o,
                                StageTimes* times) {
  FrameResult r;
  for (const auto& w : wrapped) {
    FrequencyMaps f;
    f.phase_wrapped = w;
    r.freq.push_back(f);
  }
  finish(r, amplitude, fringes, calib, o, times);
  return r;
}

}  // namespace hsure::infer
