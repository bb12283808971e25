#pragma once
// recalibration.json, which hsure-eval --fit-recalibration writes into a run
// directory and hsure-infer measure applies: its variance map
// (fpp::VarianceMap) in one place for the writer and the reader.
#include <nlohmann/json.hpp>
#include <string>

#include "fpp/uncertainty.h"

namespace hsure::infer {

// {"s2_phi": [...], "scale": [...]}: the knots and their scales.
nlohmann::json variance_map_json(const fpp::VarianceMap& map);

// The variance map of run directory `dir`'s recalibration.json; the identity
// when the run has none. Throws Error naming the file and what to do when it
// is not one of ours or its map is invalid.
fpp::VarianceMap read_variance_map(const std::string& dir);

}  // namespace hsure::infer
