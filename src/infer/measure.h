#pragma once
// From network outputs to measurements (docs/method.md sections 5, 6, 9):
// ensemble statistics, wrapped phases and their variance, TPU, height and
// XYZ, and, beyond the article, height uncertainty and the probability of a
// fringe-order error. OpenCV/fpp side of inference.
#include <opencv2/core.hpp>
#include <vector>

#include "fpp/calibration.h"
#include "fpp/pattern.h"
#include "fpp/uncertainty.h"

namespace hsure::infer {

struct FrequencyMaps {
  cv::Mat mu_n, mu_d;              // ensemble means
  cv::Mat s2_data_n, s2_data_d;    // mean predicted variance (0 for the 2-output baseline)
  cv::Mat s2_model_n, s2_model_d;  // variance across snapshots (or MC passes)
  cv::Mat s2_total_n, s2_total_d;  // (data + model) x the variance map's scale at the raw s2_phi
  cv::Mat s2_phi;                  // first-order phase variance
  cv::Mat phase_wrapped;           // atan2(mu_n, mu_d)
};

struct FrameResult {
  std::vector<FrequencyMaps> freq;  // high -> low
  std::vector<cv::Mat> phase_abs;   // TPU, NaN where invalid
  std::vector<cv::Mat> order;       // CV_32S, -1 where invalid
  cv::Mat mask_pred;                // CV_8U 0/1: predicted amplitude >= threshold, TPU valid, height in range
  cv::Mat height_mm, s_height_mm;   // NaN outside the predicted mask's valid triangulation
  cv::Mat xyz;                      // CV_32FC3
  cv::Mat p_order_error;            // probability that TPU picked a wrong order somewhere in the chain
};

struct MeasureOptions {
  double amplitude_threshold = 0.03;  // on sqrt(mu_n^2 + mu_d^2), full-scale units
  double min_height_mm = -1e9, max_height_mm = 1e9;
  std::vector<fpp::PhaseRecalibration> recalibration;  // per frequency (docs/metrics.md); empty: none
  // How the snapshots (or MC passes) are combined (fpp::EnsembleWeights).
  fpp::EnsembleWeights ensemble_weights = fpp::EnsembleWeights::kEqual;
  // The amplitude mask uses every frequency (networks) or only the highest
  // (FTP, whose low-frequency sidebands cannot be isolated, docs/ftp.md).
  bool amplitude_all_frequencies = true;
};

// Seconds spent per stage, accumulated over frames.
struct StageTimes {
  double uncertainty = 0, unwrapping = 0, triangulation = 0;
};

// mu[i][t] and log_s2_n/d[i][t]: frequency i, snapshot t, CV_32F maps
// (log_s2 empty for the baseline). Wrapped phases may instead come from FTP
// (wrapped_override, no uncertainty).
FrameResult measure_frame(const std::vector<std::vector<cv::Mat>>& mu_n, const std::vector<std::vector<cv::Mat>>& mu_d,
                          const std::vector<std::vector<cv::Mat>>& log_s2_n,
                          const std::vector<std::vector<cv::Mat>>& log_s2_d, const fpp::FringeSet& fringes,
                          const fpp::Calibration& calib, const MeasureOptions& options, StageTimes* times = nullptr);

// The same chain from given wrapped phases (FTP): no uncertainty maps.
FrameResult measure_from_phases(const std::vector<cv::Mat>& wrapped, const std::vector<cv::Mat>& amplitude,
                                const fpp::FringeSet& fringes, const fpp::Calibration& calib,
                                const MeasureOptions& options, StageTimes* times = nullptr);

}  // namespace hsure::infer
