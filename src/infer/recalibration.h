#pragma once
// recalibration.json, which hsure-eval --fit-recalibration writes into a run
// directory and hsure-infer measure applies: its fits (a variance map,
// fpp::VarianceMap, and interval quantiles, each for one kind of prediction)
// in one place for the writer and the readers.
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "fpp/uncertainty.h"

namespace hsure::infer {

// {"s2_phi": [...], "scale": [...]}: the knots and their scales.
nlohmann::json variance_map_json(const fpp::VarianceMap& map);
// {"a", "b", "c", "g0_mm", "window"}.
nlohmann::json height_step_model_json(const fpp::HeightStepModel& model);

// How a run's networks made a prediction, which a recalibration fitted on it
// holds for: the snapshots whose outputs were combined, the MC dropout
// passes and how they were weighted. The raw variance differs between them
// (an ensemble's adds the spread of its snapshots' means, MC dropout's that
// of its passes, a single snapshot's neither; precision weights move both
// terms), so a fit holds only for predictions made the same way.
struct RecalibrationFor {
  std::vector<std::string> snapshot_files;  // as run.json names them
  int mc_passes = 0;
  // One output alone is the same whatever the weights: always kEqual then.
  fpp::EnsembleWeights ensemble_weights = fpp::EnsembleWeights::kEqual;

  // From the files a measurement loaded, its MC passes (MC dropout runs the
  // last of them only) and its weights.
  static RecalibrationFor Of(std::vector<std::string> loaded_files, int mc_passes,
                             fpp::EnsembleWeights weights = fpp::EnsembleWeights::kEqual);
  // Run `run` of a prediction file's attributes ("runs", "mc_passes",
  // "ensemble_weights": equal in files written before it).
  static RecalibrationFor OfPrediction(const nlohmann::json& prediction_attributes, std::size_t run);
  // The inverse of to_json (equal weights where a fit written before them
  // names none); throws nlohmann::json::exception when `j` is not one, Error
  // for unknown weights.
  static RecalibrationFor FromJson(const nlohmann::json& j);
  nlohmann::json to_json() const;
  std::string describe() const;  // e.g. "the ensemble of 4 snapshots"
};

// Why one fit of recalibration.json, `fit`, does not hold for a prediction
// made as `made`, or "" when it does. A fit without "fitted_for" (written
// before fits recorded it) holds for none.
std::string recalibration_mismatch(const nlohmann::json& fit, const RecalibrationFor& made);

// The fits in run directory `dir`'s recalibration.json, one per kind of
// prediction fitted (an ensemble, a single snapshot, MC dropout; an empty
// array when the run has none), each with a valid variance map. A file of
// one fit, as written before a file could hold several, reads as a list of
// one. Throws Error naming the file and what to do when it is not one of
// ours or a map is invalid.
nlohmann::json read_recalibration_fits(const std::string& dir);

// The fit of `dir` that holds for a prediction made as `made`; none when the
// run has no recalibration or only fits for other kinds of prediction (then
// *skipped, when given, says which and what to do).
std::optional<nlohmann::json> recalibration_for(const std::string& dir, const RecalibrationFor& made,
                                                std::string* skipped = nullptr);

// The height-step model and variance map of recalibration_for(dir, made,
// skipped), read once; the identity when there is none.
fpp::PhaseRecalibration read_recalibration(const std::string& dir, const RecalibrationFor& made,
                                           std::string* skipped = nullptr);

// The height-step model of a fit, applied before its variance map; the
// identity for a fit without one (written before fits had it). Throws Error
// when it is not one of ours.
fpp::HeightStepModel height_step_model_of(const nlohmann::json& fit);

// Writes fits[i] (each naming its "fitted_for") into dirs[i]'s
// recalibration.json beside the fits there for other kinds of prediction,
// replacing one for the same kind; fits that name none are dropped (they hold
// for nothing). Every file is read before any is written, and each is
// replaced atomically. Throws Error when a file there is not JSON (every file
// is then left as it is).
void write_recalibration_fits(const std::vector<std::string>& dirs, const std::vector<nlohmann::json>& fits);

}  // namespace hsure::infer
