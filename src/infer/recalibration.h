#pragma once
// recalibration.json, which hsure-eval --fit-recalibration writes into a run
// directory and hsure-infer measure applies: its variance map
// (fpp::VarianceMap) in one place for the writer and the reader.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fpp/uncertainty.h"

namespace hsure::infer {

// {"s2_phi": [...], "scale": [...]}: the knots and their scales.
nlohmann::json variance_map_json(const fpp::VarianceMap& map);

// How a run's networks made a prediction, which a recalibration fitted on it
// holds for: the snapshots whose outputs were combined and the MC dropout
// passes. The raw variance differs between them (an ensemble's adds the
// spread of its snapshots' means, MC dropout's that of its passes, a single
// snapshot's neither), so a fit holds only for predictions made the same way.
struct RecalibrationFor {
  std::vector<std::string> snapshot_files;  // as run.json names them
  int mc_passes = 0;

  // From the files a measurement loaded and its MC passes (MC dropout runs
  // the last of them only).
  static RecalibrationFor Of(std::vector<std::string> loaded_files, int mc_passes);
  // Run `run` of a prediction file's attributes ("runs", "mc_passes").
  static RecalibrationFor OfPrediction(const nlohmann::json& prediction_attributes, std::size_t run);
  nlohmann::json to_json() const;
  std::string describe() const;  // e.g. "the ensemble of 4 snapshots"
};

// Why recalibration.json content `recal` does not hold for a prediction made
// as `made`, or "" when it does. A file without "fitted_for" (written before
// fits recorded it) holds for none.
std::string recalibration_mismatch(const nlohmann::json& recal, const RecalibrationFor& made);

// The variance map of run directory `dir`'s recalibration.json for a
// prediction made as `made`; the identity when the run has none, or when it
// was fitted for another kind of prediction (then *skipped, when given, says
// why). Throws Error naming the file and what to do when it is not one of
// ours or its map is invalid.
fpp::VarianceMap read_variance_map(const std::string& dir, const RecalibrationFor& made,
                                   std::string* skipped = nullptr);

}  // namespace hsure::infer
