#pragma once
// The layout of a run directory (docs/training.md, "Run directory"), written
// once: the trainer, hsure-infer and hsure-eval ask it for a file by its role
// instead of joining names. Torch-free, like run.json's owner (RunInfo).
#include <filesystem>
#include <string>
#include <vector>

#include "model/run_info.h"
#include "util/atomic_file.h"

namespace hsure::model {

class RunDirectory {
 public:
  explicit RunDirectory(std::filesystem::path root);
  const std::filesystem::path& root() const { return root_; }

  std::filesystem::path config_yaml() const;         // the effective training configuration
  std::filesystem::path run_json() const;            // RunInfo
  std::filesystem::path log() const;                 // the human log
  std::filesystem::path metrics_jsonl() const;       // one record per epoch
  std::filesystem::path metrics_csv() const;         // the same as a table
  std::filesystem::path last_checkpoint() const;     // where --resume continues
  std::filesystem::path best_checkpoint() const;     // the best validation epoch
  std::filesystem::path snapshots() const;           // the folder of the ensemble's snapshots
  std::filesystem::path recalibration_json() const;  // hsure-eval --fit-recalibration
  // An epoch's snapshot as run.json lists it (relative to the root), and
  // any such relative name as a path.
  static std::string snapshot_name(int epoch);
  std::filesystem::path file(const std::string& relative) const;
  // Every entry of the layout relative to the root, in the docs' order
  // (the snapshots as their name pattern): the docs table is tested
  // against it.
  static std::vector<std::string> layout();

  // run.json: clear errors for a folder that is not a run directory or a
  // file that is not valid JSON; written atomically.
  RunInfo read_info() const;
  void write_info(const RunInfo& info) const;
  // The root and its snapshot folder (the checkpoints' folder comes with
  // their first atomic write).
  void create() const;
  // The advisory lock a writer of this run holds (util/atomic_file.h).
  RunLock lock() const;

 private:
  std::filesystem::path root_;
};

}  // namespace hsure::model
