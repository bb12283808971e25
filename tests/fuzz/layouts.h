// The layouts the generator starts from: an HSURE dataset (docs/dataset.md)
// and an hsure-infer prediction file (docs/inference.md), as written by our
// own writers, so that byte 0 everywhere makes a file the readers accept.
#pragma once

#include <string>
#include <vector>

#include "h5_fuzz_file.h"

namespace hsure::fuzz {

inline std::vector<MapSpec> dataset_maps() {
  return {{"/hfcf", 'u', "SHW", 128, ""},
          {"/mask", 'u', "SHW", 1, ""},
          {"/n_star", 'f', "SFHW", 0.1, ""},
          {"/d_star", 'f', "SFHW", 0.2, ""},
          {"/modulation", 'f', "SFHW", 0.3, ""},
          {"/phase_psp", 'f', "SFHW", 1.0, ""},
          {"/height_psp_mm", 'f', "SHW", 2.0, ""},
          {"/split", 'u', "S", 2, ""},
          {"/seed", 'U', "S", 7, ""},
          {"/scene_json", 's', "S", 0, "{\"objects\": []}"},
          {"/truth/phase", 'f', "SFHW", 1.0, ""},
          {"/truth/projector_coord", 'f', "SHW", 10.0, ""},
          {"/truth/height_mm", 'f', "SHW", 2.0, ""},
          {"/truth/object_id", 'u', "SHW", 1, ""},
          {"/truth/shadow", 'u', "SHW", 0, ""}};
}

inline std::vector<AttrSpec> dataset_attrs(const Sizes& s) {
  const std::vector<double> counts = {64, 8, 1, 1}, steps = {4, 4, 4, 4}, periods = {14.25, 114, 912, 912};
  auto first = [&](const std::vector<double>& v) { return std::vector<double>(v.begin(), v.begin() + s.F); };
  return {{"kind", 's', {}, "simulated"},
          {"generator_version", 's', {}, "fuzz"},
          {"rig_yaml", 's', {}, ""},
          {"calibration_yaml", 's', {}, ""},
          {"scene_config_yaml", 's', {}, ""},
          {"frequency_names", 's', {}, "high,mid,low"},
          {"phase_axis", 's', {}, "cols"},
          {"fringe_counts", 'd', first(counts), ""},
          {"carrier_periods_px", 'd', first(periods), ""},
          {"psp_steps", 'i', first(steps), ""},
          {"projector_size", 'i', {912, 1140}, ""},
          {"fringe_a", 'd', {0.5}, ""},
          {"fringe_b", 'd', {0.5}, ""},
          {"normalisation", 's', {}, "I / full_scale"},
          {"full_scale", 'd', {255}, ""},
          {"amplitude_threshold", 'd', {0.03}, ""},
          {"valid_height_mm", 'd', {-5, 50}, ""},
          {"sequence_frames", 'i', {1}, ""},
          {"seed", 'U', {11}, ""}};
}

inline std::vector<MapSpec> prediction_maps() {
  std::vector<MapSpec> m = {{"/scene_index", 'i', "S", 0, ""},      {"/height_mm", 'f', "SHW", 2.0, ""},
                            {"/phase_abs", 'f', "SFHW", 1.0, ""},   {"/phase_wrapped", 'f', "SFHW", 1.0, ""},
                            {"/fringe_order", 'i', "SFHW", 0, ""},  {"/xyz", 'f', "S3HW", 1.0, ""},
                            {"/s_height_mm", 'f', "SHW", 0.01, ""}, {"/p_order_error", 'f', "SHW", 0.001, ""},
                            {"/mask_pred", 'u', "SHW", 1, ""}};
  for (const char* u : {"/mu_n", "/mu_d", "/s2_data_n", "/s2_data_d", "/s2_model_n", "/s2_model_d", "/s2_total_n",
                        "/s2_total_d", "/s2_phi"})
    m.push_back({u, 'f', "SFHW", 0.01, ""});
  return m;
}

// The prediction's JSON attribute; dataset is the file it claims to be made from.
inline std::vector<AttrSpec> prediction_attrs(const std::string& dataset, ByteReader& in) {
  const std::vector<std::string> variants = {
      "{\"dataset\": \"" + dataset +
          "\", \"variance_recalibration\": [{}, {}, {}], \"timings_s\": {\"network\": 0.5, \"streaming\": false}}",
      "{\"dataset\": \"" + dataset + "\", \"variance_recalibration\": [\"x\", 1, 1]}",
      "{\"dataset\": \"" + dataset + "\", \"timings_s\": {\"network\": \"fast\"}}",
      "{\"dataset\": \"" + dataset + "\", \"runs\": [{\"dir\": 5}, 2, \"x\"]}",
      "{\"dataset\": \"" + dataset + "\", \"runs\": 3, \"variance_recalibration\": 2}",
      "{\"dataset\": 17}",
      "[1, 2]",
      "{\"dataset\": \"" + dataset + "\""};
  return {{"hsure_prediction", 's', {}, variants[in.pick(static_cast<int>(variants.size()) * 2) % variants.size()]}};
}

}  // namespace hsure::fuzz
