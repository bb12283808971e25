#pragma once
// `hsure-data inspect`: what a dataset holds and how good its labels are.
#include <nlohmann/json.hpp>
#include <string>

namespace hsure::data {

// Counts per split, shapes, attributes, label statistics over the composite
// mask (N*, D*, modulation), and, for simulated data, the PSP label error
// against the analytic phase per frequency (wrapped-phase MAE and RMS, rad)
// and the fringe-order error rate of PSP + TPU.
nlohmann::json inspect_dataset(const std::string& path);
std::string format_inspection(const nlohmann::json& report);

}  // namespace hsure::data
