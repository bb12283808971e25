#include "infer/recalibration.h"

#include <filesystem>
#include <fstream>

#include "model/run_directory.h"
#include "util/atomic_file.h"
#include "util/error.h"

namespace hsure::infer {

nlohmann::json variance_map_json(const fpp::VarianceMap& map) { return {{"s2_phi", map.s2_phi}, {"scale", map.scale}}; }

nlohmann::json height_step_model_json(const fpp::HeightStepModel& model) {
  return {{"a", model.a}, {"b", model.b}, {"c", model.c}, {"g0_mm", model.g0_mm}, {"window", fpp::kHeightStepWindow}};
}

fpp::HeightStepModel height_step_model_of(const nlohmann::json& fit) {
  fpp::HeightStepModel m;
  if (!fit.is_object() || !fit.contains("height_step")) return m;
  try {
    const auto& j = fit["height_step"];
    m.a = j.at("a").get<double>();
    m.b = j.at("b").get<double>();
    m.c = j.at("c").get<double>();
    m.g0_mm = j.at("g0_mm").get<double>();
    check(j.at("window").get<int>() == fpp::kHeightStepWindow,
          "its height_step window is " + j["window"].dump() + ", this version computes " +
              std::to_string(fpp::kHeightStepWindow) + " x " + std::to_string(fpp::kHeightStepWindow) +
              ": refit it with hsure-eval --fit-recalibration");
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("a recalibration's height_step is not ours (") + e.what() +
                "): refit it with hsure-eval --fit-recalibration, or measure with --no-recalibration");
  }
  m.Check();
  return m;
}

RecalibrationFor RecalibrationFor::Of(std::vector<std::string> loaded_files, int mc_passes,
                                      fpp::EnsembleWeights weights) {
  if (mc_passes > 0 && !loaded_files.empty()) loaded_files = {loaded_files.back()};
  if (mc_passes == 0 && loaded_files.size() == 1) weights = fpp::EnsembleWeights::kEqual;
  return {std::move(loaded_files), mc_passes, weights};
}

RecalibrationFor RecalibrationFor::OfPrediction(const nlohmann::json& prediction_attributes, std::size_t run) {
  const auto& runs = prediction_attributes.at("runs");
  check(run < runs.size(), "the prediction lists no run " + std::to_string(run));
  return Of(runs[run].value("snapshot_files", std::vector<std::string>{}), prediction_attributes.value("mc_passes", 0),
            fpp::parse_ensemble_weights(prediction_attributes.value("ensemble_weights", std::string("equal"))));
}

RecalibrationFor RecalibrationFor::FromJson(const nlohmann::json& j) {
  return {j.at("snapshot_files").get<std::vector<std::string>>(), j.at("mc_passes").get<int>(),
          fpp::parse_ensemble_weights(j.value("ensemble_weights", std::string("equal")))};
}

nlohmann::json RecalibrationFor::to_json() const {
  return {{"snapshot_files", snapshot_files},
          {"mc_passes", mc_passes},
          {"ensemble_weights", fpp::to_string(ensemble_weights)}};
}

std::string RecalibrationFor::describe() const {
  std::string files;
  for (const auto& f : snapshot_files) files += (files.empty() ? "" : ", ") + f;
  const std::string weighted = ensemble_weights == fpp::EnsembleWeights::kPrecision ? ", weighted by precision" : "";
  if (mc_passes > 0) return "MC dropout, " + std::to_string(mc_passes) + " passes of " + files + weighted;
  if (snapshot_files.size() == 1) return "the single snapshot " + files;
  return "the ensemble of " + std::to_string(snapshot_files.size()) + " snapshots (" + files + ")" + weighted;
}

std::string recalibration_mismatch(const nlohmann::json& fit, const RecalibrationFor& made) {
  if (!fit.is_object() || !fit.contains("fitted_for"))
    return "it does not say which prediction it was fitted for (written by an earlier version)";
  RecalibrationFor fitted;
  try {
    fitted = RecalibrationFor::FromJson(fit["fitted_for"]);
  } catch (const nlohmann::json::exception& e) {
    return std::string("its fitted_for is not ours (") + e.what() + ")";
  } catch (const Error& e) {
    return std::string("its fitted_for is not ours (") + e.what() + ")";
  }
  if (fitted.snapshot_files == made.snapshot_files && fitted.mc_passes == made.mc_passes &&
      fitted.ensemble_weights == made.ensemble_weights)
    return "";
  return "it was fitted for " + fitted.describe() + ", this prediction is " + made.describe();
}

namespace {

const char* const kAdvice = ": refit it with hsure-eval --fit-recalibration, or measure with --no-recalibration";

nlohmann::json parse_file(const std::filesystem::path& path) {
  try {
    return nlohmann::json::parse(std::ifstream(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + path.string() + "' is not a recalibration of ours (" + e.what() + ")" + kAdvice);
  }
}

// A file's fits: its "fits", or the file itself where it is one fit (before
// a file could hold several).
nlohmann::json fits_of(const nlohmann::json& j) {
  if (j.is_object() && j.contains("fits")) return j["fits"];
  return nlohmann::json::array({j});
}

fpp::VarianceMap variance_map_of(const nlohmann::json& fit, const std::filesystem::path& path) {
  fpp::VarianceMap map;
  try {
    check(fit.is_object() && fit.contains("variance_map"),
          "'" + path.string() + "' has no variance_map (written by an earlier version, or not ours)" + kAdvice);
    map.s2_phi = fit["variance_map"].at("s2_phi").get<std::vector<double>>();
    map.scale = fit["variance_map"].at("scale").get<std::vector<double>>();
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + path.string() + "' is not a recalibration of ours (" + e.what() + ")" + kAdvice);
  }
  try {
    map.Check();
  } catch (const Error& e) {
    throw Error("'" + path.string() + "': " + e.what() + kAdvice);
  }
  return map;
}

}  // namespace

nlohmann::json read_recalibration_fits(const std::string& dir) {
  const std::filesystem::path path = model::RunDirectory(dir).recalibration_json();
  if (!std::filesystem::is_regular_file(path)) return nlohmann::json::array();
  nlohmann::json fits = fits_of(parse_file(path));
  check(fits.is_array(), "'" + path.string() + "': its fits are not a list" + std::string(kAdvice));
  for (const auto& fit : fits) {
    variance_map_of(fit, path);
    try {
      height_step_model_of(fit);
    } catch (const Error& e) {
      throw Error("'" + path.string() + "': " + e.what());
    }
  }
  return fits;
}

std::optional<nlohmann::json> recalibration_for(const std::string& dir, const RecalibrationFor& made,
                                                std::string* skipped) {
  const nlohmann::json fits = read_recalibration_fits(dir);
  std::string why;
  for (const auto& fit : fits) {
    const std::string mismatch = recalibration_mismatch(fit, made);
    if (mismatch.empty()) return fit;
    why += (why.empty() ? "" : "; ") + mismatch;
  }
  // Fits for other kinds of prediction are not an error: this one is
  // measured raw, and the caller says why.
  if (skipped && !fits.empty())
    *skipped = "'" + model::RunDirectory(dir).recalibration_json().string() + "' not applied: " + why +
               "; measured with the raw variance (to recalibrate this kind of prediction, measure the val split "
               "the same way and fit it with hsure-eval --fit-recalibration)";
  return std::nullopt;
}

fpp::PhaseRecalibration read_recalibration(const std::string& dir, const RecalibrationFor& made, std::string* skipped) {
  const auto fit = recalibration_for(dir, made, skipped);
  if (!fit) return {};
  return {height_step_model_of(*fit), variance_map_of(*fit, model::RunDirectory(dir).recalibration_json())};
}

void write_recalibration_fits(const std::vector<std::string>& dirs, const std::vector<nlohmann::json>& fits) {
  check(dirs.size() == fits.size(), "one recalibration fit per run directory");
  std::vector<std::pair<std::string, std::string>> files;  // path, new content
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    const nlohmann::json& fit = fits[i];
    check(fit.contains("fitted_for"), "a recalibration fit must say which prediction it was fitted for");
    const std::filesystem::path path = model::RunDirectory(dirs[i]).recalibration_json();
    const RecalibrationFor made = RecalibrationFor::FromJson(fit["fitted_for"]);
    nlohmann::json kept = nlohmann::json::array();
    if (std::filesystem::is_regular_file(path)) {
      nlohmann::json old;
      try {
        old = nlohmann::json::parse(std::ifstream(path));
      } catch (const nlohmann::json::exception& e) {
        throw Error("'" + path.string() + "' is not JSON (" + e.what() +
                    "): move it away and fit again; no recalibration was written");
      }
      const nlohmann::json old_fits = fits_of(old);
      if (old_fits.is_array())
        for (const auto& f : old_fits)
          if (f.is_object() && f.contains("fitted_for") && !recalibration_mismatch(f, made).empty()) kept.push_back(f);
    }
    kept.push_back(fit);
    files.emplace_back(path.string(), nlohmann::json({{"fits", kept}}).dump(2) + "\n");
  }
  for (const auto& [path, text] : files) write_file_atomic(path, text);
}

}  // namespace hsure::infer
