#pragma once
// run.json, the record of a run directory: written by hsure-train after every
// epoch, read by hsure-infer (which networks, trained on what) and by the
// scripts (status). One owner for its keys; torch-free.
#include <nlohmann/json.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace hsure::model {

struct RunInfo {
  // What was trained on what, and how.
  std::string frequency, dataset, device, launcher;
  int threads = 0;
  std::string kind;  // hsunet | unet
  int width = 0, depth = 0;
  double dropout = 0, logvar_min = -16, logvar_max = 2;
  std::vector<int64_t> input_size;  // [H, W]
  int world_size = 1, accumulation = 1;
  std::string precision;  // fp32 | bf16 | fp16 (auto resolved); empty in runs older than the key
  std::string hsure_version, git_commit;
  // How far it got.
  std::string status;                  // running | completed | early_stopped
  std::vector<std::string> snapshots;  // relative to the run directory
  int best_epoch = 0, epochs_run = 0;
  std::optional<double> best_val;  // none before the first validation

  nlohmann::json to_json() const;
  // The "what was trained on what, and how" keys alone: a snapshot's metadata.
  nlohmann::json setup_json() const;
  // Throws hsure::Error naming `where` and the key for a missing required
  // key (frequency, kind, input_size, status, snapshots) or a mistyped one.
  static RunInfo from_json(const nlohmann::json& j, const std::string& where);
};

// DIR/run.json; clear errors for a folder that is not a run directory or a
// file that is not valid JSON.
RunInfo read_run_info(const std::string& dir);
// Written atomically (util/atomic_file.h).
void write_run_info(const std::string& dir, const RunInfo& info);

}  // namespace hsure::model
