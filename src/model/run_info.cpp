#include "model/run_info.h"

#include "util/error.h"

namespace hsure::model {

nlohmann::json RunInfo::to_json() const {
  nlohmann::json j = setup_json();
  progress_fields(*this, [&](const char* key, const auto& value, bool) { j[key] = value; });
  j["best_val"] = best_val ? nlohmann::json(*best_val) : nlohmann::json(nullptr);
  return j;
}

nlohmann::json RunInfo::setup_json() const {
  nlohmann::json j;
  setup_fields(*this, [&](const char* key, const auto& value, bool) { j[key] = value; });
  return j;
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
  setup_fields(r, get);
  progress_fields(r, get);
  if (j.contains("best_val") && !j.at("best_val").is_null()) {
    double v = 0;
    get("best_val", v, false);
    r.best_val = v;
  }
  check(r.input_size.size() == 2 && r.input_size[0] > 0 && r.input_size[1] > 0,
        "'" + where + "': input_size must be [height, width]");
  return r;
}

}  // namespace hsure::model
