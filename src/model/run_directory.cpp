#include "model/run_directory.h"

#include <cstdio>
#include <fstream>

#include "util/error.h"

namespace fs = std::filesystem;

namespace hsure::model {

RunDirectory::RunDirectory(fs::path root) : root_(std::move(root)) {}

fs::path RunDirectory::config_yaml() const { return root_ / "config.yaml"; }
fs::path RunDirectory::run_json() const { return root_ / "run.json"; }
fs::path RunDirectory::log() const { return root_ / "train.log"; }
fs::path RunDirectory::metrics_jsonl() const { return root_ / "metrics.jsonl"; }
fs::path RunDirectory::metrics_csv() const { return root_ / "metrics.csv"; }
fs::path RunDirectory::last_checkpoint() const { return root_ / "checkpoints" / "last.pt"; }
fs::path RunDirectory::best_checkpoint() const { return root_ / "checkpoints" / "best.pt"; }
fs::path RunDirectory::snapshots() const { return root_ / "snapshots"; }
fs::path RunDirectory::recalibration_json() const { return root_ / "recalibration.json"; }

std::string RunDirectory::snapshot_name(int epoch) {
  char name[32];
  std::snprintf(name, sizeof name, "epoch_%04d.pt", epoch);
  return (RunDirectory("").snapshots() / name).generic_string();
}

fs::path RunDirectory::file(const std::string& relative) const { return root_ / relative; }

std::vector<std::string> RunDirectory::layout() {
  const RunDirectory r("");
  std::vector<std::string> out;
  for (const fs::path& p : {r.config_yaml(), r.run_json(), r.log(), r.metrics_jsonl(), r.metrics_csv(),
                            r.last_checkpoint(), r.best_checkpoint()})
    out.push_back(p.generic_string());
  out.push_back((r.snapshots() / "epoch_NNNN.pt").generic_string());
  out.push_back(r.recalibration_json().generic_string());
  return out;
}

RunInfo RunDirectory::read_info() const {
  const fs::path path = run_json();
  check(fs::is_regular_file(path),
        "'" + root_.string() + "' is not a run directory (no run.json): train it with hsure-train");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(std::ifstream(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + path.string() + "' is not valid JSON: " + e.what());
  }
  return RunInfo::from_json(j, path.string());
}

void RunDirectory::write_info(const RunInfo& info) const {
  write_file_atomic(run_json().string(), info.to_json().dump(2) + "\n");
}

void RunDirectory::create() const { fs::create_directories(snapshots()); }

RunLock RunDirectory::lock() const { return RunLock(root_.string()); }

}  // namespace hsure::model
