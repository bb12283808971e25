#pragma once
// run.json, the record of a run directory: written by hsure-train after every
// epoch, read by hsure-infer (which networks, trained on what) and by the
// scripts (status), both through model::RunDirectory. One owner for its
// keys; torch-free.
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

 private:
  // Every key once, with its member and whether a run.json must have it:
  // f(key, member, required), the setup keys first; writer and reader both
  // walk this list. best_val (null before the first validation) is apart.
  template <class Self, class F>
  static void setup_fields(Self& r, F&& f) {
    f("frequency", r.frequency, true);
    f("dataset", r.dataset, false);
    f("device", r.device, false);
    f("threads", r.threads, false);
    f("launcher", r.launcher, false);
    f("kind", r.kind, true);
    f("width", r.width, false);
    f("depth", r.depth, false);
    f("dropout", r.dropout, false);
    f("logvar_min", r.logvar_min, false);
    f("logvar_max", r.logvar_max, false);
    f("input_size", r.input_size, true);
    f("world_size", r.world_size, false);
    f("accumulation", r.accumulation, false);
    f("precision", r.precision, false);
    f("hsure_version", r.hsure_version, false);
    f("git_commit", r.git_commit, false);
  }
  template <class Self, class F>
  static void progress_fields(Self& r, F&& f) {
    f("status", r.status, true);
    f("snapshots", r.snapshots, true);
    f("best_epoch", r.best_epoch, false);
    f("epochs_run", r.epochs_run, false);
  }
};

}  // namespace hsure::model
