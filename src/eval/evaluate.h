#pragma once
// `hsure-eval`: accuracy and uncertainty quality of prediction files against
// a dataset (docs/metrics.md), and the comparison table of the article.
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

namespace hsure::eval {

struct EvalRequest {
  std::vector<std::pair<std::string, std::string>> predictions;  // (method name, prediction file)
  std::string data;
  std::string out;  // report folder: report.json, report.md
  int ence_bins = 10;
};

nlohmann::json evaluate(const EvalRequest& request);
std::string format_report(const nlohmann::json& report);

// Equal-count bins of the raw phase variance a variance map is fitted over.
constexpr int kRecalibrationBins = 20;

// Variance recalibration: per frequency a variance map (fit_variance_map over
// `bins` bins; 1 bin: one scale for every pixel) and the interval
// recalibration, fitted over the composite mask of the prediction's frames
// (fit them on the val split) and written as recalibration.json into each run
// directory the predictions came from.
nlohmann::json fit_recalibration(const std::string& prediction, const std::string& data, int bins = kRecalibrationBins);

}  // namespace hsure::eval
