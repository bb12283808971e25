#include "infer/recalibration.h"

#include <filesystem>
#include <fstream>

#include "model/run_directory.h"
#include "util/error.h"

namespace hsure::infer {

nlohmann::json variance_map_json(const fpp::VarianceMap& map) { return {{"s2_phi", map.s2_phi}, {"scale", map.scale}}; }

RecalibrationFor RecalibrationFor::Of(std::vector<std::string> loaded_files, int mc_passes) {
  if (mc_passes > 0 && !loaded_files.empty()) loaded_files = {loaded_files.back()};
  return {std::move(loaded_files), mc_passes};
}

RecalibrationFor RecalibrationFor::OfPrediction(const nlohmann::json& prediction_attributes, std::size_t run) {
  const auto& runs = prediction_attributes.at("runs");
  check(run < runs.size(), "the prediction lists no run " + std::to_string(run));
  return Of(runs[run].value("snapshot_files", std::vector<std::string>{}), prediction_attributes.value("mc_passes", 0));
}

nlohmann::json RecalibrationFor::to_json() const {
  return {{"snapshot_files", snapshot_files}, {"mc_passes", mc_passes}};
}

std::string RecalibrationFor::describe() const {
  std::string files;
  for (const auto& f : snapshot_files) files += (files.empty() ? "" : ", ") + f;
  if (mc_passes > 0) return "MC dropout, " + std::to_string(mc_passes) + " passes of " + files;
  if (snapshot_files.size() == 1) return "the single snapshot " + files;
  return "the ensemble of " + std::to_string(snapshot_files.size()) + " snapshots (" + files + ")";
}

std::string recalibration_mismatch(const nlohmann::json& recal, const RecalibrationFor& made) {
  if (!recal.is_object() || !recal.contains("fitted_for"))
    return "it does not say which prediction it was fitted for (written by an earlier version)";
  RecalibrationFor fitted;
  try {
    fitted.snapshot_files = recal["fitted_for"].at("snapshot_files").get<std::vector<std::string>>();
    fitted.mc_passes = recal["fitted_for"].at("mc_passes").get<int>();
  } catch (const nlohmann::json::exception& e) {
    return std::string("its fitted_for is not ours (") + e.what() + ")";
  }
  if (fitted.snapshot_files == made.snapshot_files && fitted.mc_passes == made.mc_passes) return "";
  return "it was fitted for " + fitted.describe() + ", this prediction is " + made.describe();
}

fpp::VarianceMap read_variance_map(const std::string& dir, const RecalibrationFor& made, std::string* skipped) {
  const std::filesystem::path path = model::RunDirectory(dir).recalibration_json();
  if (!std::filesystem::is_regular_file(path)) return {};
  const std::string advice = ": refit it with hsure-eval --fit-recalibration, or measure with --no-recalibration";
  fpp::VarianceMap map;
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(std::ifstream(path));
    check(j.is_object() && j.contains("variance_map"),
          "'" + path.string() + "' has no variance_map (written by an earlier version, or not ours)" + advice);
    map.s2_phi = j["variance_map"].at("s2_phi").get<std::vector<double>>();
    map.scale = j["variance_map"].at("scale").get<std::vector<double>>();
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + path.string() + "' is not a recalibration of ours (" + e.what() + ")" + advice);
  }
  try {
    map.Check();
  } catch (const Error& e) {
    throw Error("'" + path.string() + "': " + e.what() + advice);
  }
  // A valid fit for another kind of prediction is not an error: this one is
  // measured raw, and the caller says why.
  const std::string mismatch = recalibration_mismatch(j, made);
  if (mismatch.empty()) return map;
  if (skipped)
    *skipped = "'" + path.string() + "' not applied: " + mismatch +
               "; measured with the raw variance (to recalibrate this kind of prediction, measure the val split "
               "the same way and fit it with hsure-eval --fit-recalibration)";
  return {};
}

}  // namespace hsure::infer
