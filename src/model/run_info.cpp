#include "model/run_info.h"

#include <filesystem>
#include <fstream>

#include "util/atomic_file.h"
#include "util/error.h"

namespace hsure::model {

nlohmann::json RunInfo::to_json() const {
  nlohmann::json j = setup_json();
  j.update({{"status", status},
            {"snapshots", snapshots},
            {"best_epoch", best_epoch},
            {"best_val", best_val ? nlohmann::json(*best_val) : nlohmann::json(nullptr)},
            {"epochs_run", epochs_run}});
  return j;
}

nlohmann::json RunInfo::setup_json() const {
  return {{"frequency", frequency},   {"dataset", dataset},
          {"device", device},         {"threads", threads},
          {"launcher", launcher},     {"kind", kind},
          {"width", width},           {"depth", depth},
          {"dropout", dropout},       {"logvar_min", logvar_min},
          {"logvar_max", logvar_max}, {"input_size", input_size},
          {"world_size", world_size}, {"accumulation", accumulation},
          {"precision", precision},   {"hsure_version", hsure_version},
          {"git_commit", git_commit}};
}

RunInfo RunInfo::from_json(const nlohmann::json& j, const std::string& where) {
  check(j.is_object(), "'" + where + "' is not a JSON object");
  auto get = [&](const char* key, auto& value, bool required) {
    if (!j.contains(key)) {
      check(!required, "'" + where + "' has no '" + key + "': it is not a run.json of hsure-train");
      return;
    }
    try {
      j.at(key).get_to(value);
    } catch (const nlohmann::json::exception&) {
      throw Error("'" + where + "': '" + key + "' has the wrong type (" + j.at(key).dump() + ")");
    }
  };
  RunInfo r;
  get("frequency", r.frequency, true);
  get("kind", r.kind, true);
  get("input_size", r.input_size, true);
  get("status", r.status, true);
  get("snapshots", r.snapshots, true);
  get("dataset", r.dataset, false);
  get("device", r.device, false);
  get("threads", r.threads, false);
  get("launcher", r.launcher, false);
  get("width", r.width, false);
  get("depth", r.depth, false);
  get("dropout", r.dropout, false);
  get("logvar_min", r.logvar_min, false);
  get("logvar_max", r.logvar_max, false);
  get("world_size", r.world_size, false);
  get("accumulation", r.accumulation, false);
  get("precision", r.precision, false);
  get("hsure_version", r.hsure_version, false);
  get("git_commit", r.git_commit, false);
  get("best_epoch", r.best_epoch, false);
  get("epochs_run", r.epochs_run, false);
  if (j.contains("best_val") && !j.at("best_val").is_null()) {
    double v = 0;
    get("best_val", v, false);
    r.best_val = v;
  }
  check(r.input_size.size() == 2 && r.input_size[0] > 0 && r.input_size[1] > 0,
        "'" + where + "': input_size must be [height, width]");
  return r;
}

RunInfo read_run_info(const std::string& dir) {
  const std::filesystem::path path = std::filesystem::path(dir) / "run.json";
  check(std::filesystem::is_regular_file(path),
        "'" + dir + "' is not a run directory (no run.json): train it with hsure-train");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(std::ifstream(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + path.string() + "' is not valid JSON: " + e.what());
  }
  return RunInfo::from_json(j, path.string());
}

void write_run_info(const std::string& dir, const RunInfo& info) {
  write_file_atomic((std::filesystem::path(dir) / "run.json").string(), info.to_json().dump(2) + "\n");
}

}  // namespace hsure::model
