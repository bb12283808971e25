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

// Variance recalibration: per frequency the scale c = mean(r_phi^2 / s2_phi)
// over the composite mask of the prediction's frames (fit it on the val split),
// written as recalibration.json into each run directory the predictions came from.
nlohmann::json fit_recalibration(const std::string& prediction, const std::string& data);

}  // namespace hsure::eval
